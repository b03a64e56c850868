// Earth mover's distance between two equal-size point clouds: the mean Euclidean (not squared)
// distance over an optimal bijection, EMD(A, B) = min_pi 1/n sum_i |a_i - b_pi(i)|.
//   exact:   Hungarian algorithm (shortest augmenting paths with potentials, O(n^3), double) — the
//            reference, used by the tests and by `genudc eval --emd exact`.
//   auction: Bertsekas' forward auction with epsilon scaling (float costs, per-point candidate lists
//            with an exactness test, SIMD full-row rescans when the test fails). Its
//            matching costs at most n * eps_final more than the optimum, i.e. the mean is at most
//            eps_final above the exact EMD (the tests and `genudc bench eval` measure the actual gap).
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
  double eps_final_rel = 5e-4;  // eps_final = eps_final_rel * (diagonal of the joint bounding box)
  double eps_factor = 8;        // eps divides by this between phases
};
struct AuctionStats {
  int phases = 0;
  int64_t bids = 0;
  int64_t full_scans = 0;  // bids whose candidate list could not prove its choice (rescanned the row)
  double eps_final = 0;  // absolute: bound on (auction EMD - exact EMD)
};

double emd_exact(const PointCloud& a, const PointCloud& b);
double emd_auction(const PointCloud& a, const PointCloud& b, const AuctionOptions& opt = {}, AuctionStats* stats = nullptr);
double emd(const PointCloud& a, const PointCloud& b, EmdMethod method);

std::vector<double> emd_matrix(const std::vector<PointCloud>& a, const std::vector<PointCloud>& b, bool same_set,
                               EmdMethod method, Progress* progress = nullptr);

namespace detail {
// Over j in [0, n) (n a multiple of 16) of v_j = cost[j] + price[j]: the smallest value, its lowest
// index, and the second smallest value (a duplicate of the smallest counts).
struct TwoMin {
  float best, second;
  int arg;
};
TwoMin row_two_min_avx2(const float* cost, const float* price, int n);
TwoMin row_two_min_avx512(const float* cost, const float* price, int n);
// out[j] = |p - b_j| for j in [0, m), m a multiple of 16, b as x[], y[], z[].
void distance_row_avx2(float px, float py, float pz, const float* bx, const float* by, const float* bz, int m, float* out);
// Over candidate k < count of v_k = cost[k] + price[idx[k]] (idx ascending): as row_two_min, with
// arg the object index idx[k].
TwoMin candidates_two_min_avx512(const float* cost, const int* idx, const float* price, int count);
// Copies the j < n with row[j] <= tau, in ascending order, to idx/cost (which need n + 16 slots);
// returns how many.
int collect_below_avx512(const float* row, int n, float tau, int* idx, float* cost);
void distance_row_avx512(float px, float py, float pz, const float* bx, const float* by, const float* bz, int m, float* out);
}  // namespace detail

}  // namespace genudc
