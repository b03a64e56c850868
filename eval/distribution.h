// Set-level metrics over pairwise distance matrices (PointFlow's `lgan_mmd_cov` and `knn`, k = 1).
//   D_gr: (n_gen x n_ref) distances between generated and reference shapes (row-major).
//   MMD = mean over references of the distance to the closest generated shape.
//   COV = |{ argmin_ref D_gr[g, :] : g }| / n_ref (fraction of references that are the nearest
//         reference of some generated shape). argmin ties: the lowest reference index.
//   1-NNA: leave-one-out 1-nearest-neighbour classification of gen u ref with
//         M = [[D_rr, D_rg], [D_gr, D_gg]] (self excluded); accuracy in [0, 1], 0.5 is ideal.
//   Tie rule (1-NNA): every point at the minimal distance votes with equal weight, and when that
//   minimal distance is 0 the point itself votes too (an exact duplicate cannot be told apart from
//   the point). So two identical sets score exactly 0.5; points whose nearest distance is shared
//   by one same-set and one other-set point count as half right. Without exact ties this is
//   PointFlow's rule.
#pragma once
#include <vector>

namespace genudc {

struct MmdCov {
  double mmd = 0, cov = 0;
};

MmdCov mmd_cov(const std::vector<double>& d_gr, int n_gen, int n_ref);

// d_rr (n_ref x n_ref), d_gg (n_gen x n_gen), d_gr (n_gen x n_ref); diagonals are ignored.
double one_nna(const std::vector<double>& d_rr, const std::vector<double>& d_gg, const std::vector<double>& d_gr,
               int n_gen, int n_ref);

}  // namespace genudc
