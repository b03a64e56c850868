// Chamfer distance (PointFlow convention): squared nearest-neighbour distances, sum of the two
// directional means:  CD(A, B) = mean_a min_b |a - b|^2 + mean_b min_a |a - b|^2.
#pragma once
#include <vector>

#include "pointcloud.h"

namespace genudc {

// Reference: double precision brute force, readable.
double chamfer_reference(const PointCloud& a, const PointCloud& b);

// A cloud laid out for the fast kernel: coordinates as x[], y[], z[] padded with far-away points to a
// multiple of kChamferPad (padding never wins a minimum).
struct ChamferCloud {
  static constexpr int kChamferPad = 64;
  int n = 0;
  std::vector<float> x, y, z;  // (n_padded,)
};
ChamferCloud chamfer_prepare(const PointCloud& pc);

// Fast: fused tile + running-min SIMD kernel (point_kernels.h, AVX-512 or AVX2 by best_isa()); never forms the
// na x nb matrix. One thread per call (matrices parallelise over pairs).
double chamfer(const ChamferCloud& a, const ChamferCloud& b);
inline double chamfer(const PointCloud& a, const PointCloud& b) { return chamfer(chamfer_prepare(a), chamfer_prepare(b)); }

// The per-point minima themselves: min_a[i] = min_j |a_i - b_j|^2 (size a.n), min_b likewise.
void chamfer_minima(const ChamferCloud& a, const ChamferCloud& b, std::vector<float>& min_a, std::vector<float>& min_b);

// The full matrix between two sets (symmetric when `same_set`: a == b).
std::vector<double> chamfer_matrix(const std::vector<ChamferCloud>& a, const std::vector<ChamferCloud>& b, bool same_set,
                                   Progress* progress = nullptr);

}  // namespace genudc
