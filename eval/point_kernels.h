// The point-cloud kernels of the evaluator (Chamfer, auction EMD), in the tensor/kernels convention:
// a readable scalar reference per kernel (point_kernels_ref.cpp), SIMD drivers written once over the
// xsimd Arch (point_kernels_simd.h), thin ISA files (point_kernels_avx2.cpp, point_kernels_avx512.cpp)
// and a table of one ISA's kernels chosen at run time (point_kernels(best_isa())). Every kernel
// OVERWRITES its outputs. The SIMD kernels return exactly what the references return (min / compare
// / one fma chain per distance in the same order), so Chamfer and EMD do not depend on the ISA.
#pragma once
#include <cstdint>

#include "tensor/cpu.h"

namespace genudc {

// Smallest value, its lowest index, and the second smallest value (a duplicate of the smallest
// counts as the second).
struct TwoMin {
  float best, second;
  int arg;
};

// out[j] = |p - b_j| = sqrt(fma(dz, dz, fma(dy, dy, dx * dx))) for j in [0, m), m a multiple of 16,
// b as x[], y[], z[].
using DistanceRowFn = void (*)(float px, float py, float pz, const float* bx, const float* by, const float* bz, int m,
                               float* out);
// Over j in [0, n) (n a multiple of 16) of v_j = cost[j] + price[j], stored to values[j]: TwoMin.
using RowTwoMinFn = TwoMin (*)(const float* cost, const float* price, int n, float* values);
// Over candidate k < count of v_k = cost[k] + price[idx[k]] (idx ascending; 16-bit, so at most
// kMaxAuctionPoints objects, emd.h): TwoMin with arg the
// object index idx[k]; {inf, inf, -1} when count = 0.
using CandidatesTwoMinFn = TwoMin (*)(const float* cost, const uint16_t* idx, const float* price, int count);
// The j < n with values[j] <= tau, in ascending order: j to idx, cost[j] to cost_out (both need
// limit + 16 slots). Returns how many, or stops early with a count > limit once there are more (a
// SIMD kernel may then count up to 15 more).
using CollectBelowFn = int (*)(const float* values, const float* cost, int n, float tau, int limit, uint16_t* idx,
                               float* cost_out);
// Chamfer minima: a as ax/ay/az with na points (any na >= 1), b as bx/by/bz with nb points (nb a
// multiple of 64): min_a[i] = min_j |a_i - b_j|^2 (na), min_b[j] = min_i |a_i - b_j|^2 (nb), each
// squared distance fma(dz, dz, fma(dy, dy, dx * dx)). scratch: at least 16 * na floats.
using ChamferMinimaFn = void (*)(const float* ax, const float* ay, const float* az, int na, const float* bx,
                                 const float* by, const float* bz, int nb, float* min_a, float* min_b, float* scratch);

struct PointKernels {
  DistanceRowFn distance_row;
  RowTwoMinFn row_two_min;
  CandidatesTwoMinFn candidates_two_min;
  CollectBelowFn collect_below;
  ChamferMinimaFn chamfer_minima;
};

// The kernels of one ISA (tests cover both on one machine); point_kernels() = those of best_isa().
const PointKernels& point_kernels(Isa isa);
inline const PointKernels& point_kernels() { return point_kernels(best_isa()); }
// The scalar references (the contracts above, one element per loop body).
const PointKernels& point_kernels_ref();

}  // namespace genudc
