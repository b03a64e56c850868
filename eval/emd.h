// Earth mover's distance between two equal-size point clouds: the mean Euclidean (not squared)
// distance over an optimal bijection, EMD(A, B) = min_pi 1/n sum_i |a_i - b_pi(i)|.
//   exact:   Hungarian algorithm (shortest augmenting paths with potentials, O(n^3), double) — the
//            reference, used by the tests and by `genudc eval --emd exact`.
//   auction: Bertsekas' forward auction with epsilon scaling, warm-started from a coarse solve
//            (float costs, per-point candidate lists with an exactness test, SIMD full-row rescans
//            when the test fails; kernels in point_kernels.h). Its matching costs at most n * eps_final more than the optimum,
//            i.e. the mean is at most eps_final above the exact EMD (the tests and `genudc bench eval`
//            measure the actual gap).
// The warm start: the auction on an evenly strided subsample of n / coarse_ratio points of each cloud
// runs the first, coarse epsilon phases; its prices, extended to all of b as the largest 1-Lipschitz
// function below them (p_j = max_k p_k - |b_j - b_k|), start the full auction at coarse_eps_rel. Only
// the starting prices change: the guarantee is that of any auction (it holds for every start).
#pragma once
#include <cstdint>
#include <string>
#include <vector>

#include "pointcloud.h"

namespace genudc {

class Progress;

enum class EmdMethod { exact, auction };
EmdMethod parse_emd_method(const std::string& name);  // "exact" | "approx" (= auction)
const char* emd_method_name(EmdMethod m);              // "exact-hungarian" | "auction"

// Minimum-cost perfect matching of a dense n x n cost matrix (row-major). Returns the total cost;
// match (optional) gets the column of each row.
double assignment_exact(const std::vector<double>& cost, int n, std::vector<int>* match = nullptr);

struct AuctionOptions {
  double eps_final_rel = 5e-4;     // eps_final = eps_final_rel * D, D = diagonal of the joint bounding box
  double eps_factor = 8;           // eps starts at D / eps_factor and divides by it between phases
  int coarse_ratio = 8;            // warm start from n / coarse_ratio points (off: <= 1, or fewer than 64)
  double coarse_eps_rel = 1. / 64;  // the coarse solve ends, the full one starts, at coarse_eps_rel * D
};
struct AuctionStats {
  int phases = 0;          // of the full-size auction
  int64_t bids = 0;        // of the full-size auction
  int64_t full_scans = 0;  // bids whose candidate list could not prove its choice (rescanned the row)
  int64_t coarse_bids = 0;
  double eps_final = 0;  // absolute: bound on (auction EMD - exact EMD)
};

// Throws std::invalid_argument unless a and b have the same, non-zero number of points.
void check_emd_pair(const PointCloud& a, const PointCloud& b);

double emd_exact(const PointCloud& a, const PointCloud& b);
double emd_auction(const PointCloud& a, const PointCloud& b, const AuctionOptions& opt = {}, AuctionStats* stats = nullptr);
double emd(const PointCloud& a, const PointCloud& b, EmdMethod method);

std::vector<double> emd_matrix(const std::vector<PointCloud>& a, const std::vector<PointCloud>& b, bool same_set,
                               EmdMethod method, Progress* progress = nullptr);

// Candidate lists hold 16-bit object indices (point_kernels.h; a sixth less memory traffic per bid than
// 32-bit with the float cost beside them): the auction takes at most kMaxAuctionPoints points.
constexpr int kMaxAuctionPoints = 65536;

}  // namespace genudc
