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

// Memorisation, from the same matrices: how far each generated shape lies from its nearest reference,
// against how far each reference lies from its nearest *other* reference (leave-one-out).
//   nn_gen_median: median over generated shapes of min_r D_gr[g, r]
//   nn_ref_median: median over references of min_{r' != r} D_rr[r, r']
//   ratio = nn_gen_median / nn_ref_median: about 1 (or more) for shapes drawn afresh from the data's
//         distribution, near 0 for copies of the references.
//   copy_share: share of generated shapes nearer to a reference than the 10th percentile of the
//         references' leave-one-out distances (closer than 90 % of references are to any other one);
//         about 0.1 for fresh draws, 1 for a generator that returns training shapes.
struct Novelty {
  double nn_gen_median = 0, nn_ref_median = 0, ratio = 0, copy_share = 0, copy_threshold = 0;
  std::vector<double> nn_gen;  // per generated shape
};
// d_rr needs n_ref >= 2.
Novelty novelty(const std::vector<double>& d_rr, const std::vector<double>& d_gr, int n_gen, int n_ref);

// d_rr (n_ref x n_ref), d_gg (n_gen x n_gen), d_gr (n_gen x n_ref); diagonals are ignored.
double one_nna(const std::vector<double>& d_rr, const std::vector<double>& d_gg, const std::vector<double>& d_gr,
               int n_gen, int n_ref);

}  // namespace genudc
