// The pointwise conv3d's plans (conv3d_pointwise.h): shapes to plans, workspace from the caching
// allocator, the ISA's kernel.
#include "conv3d_pointwise.h"

#include <omp.h>

#include <algorithm>

#include "conv3d_pack.h"
#include "tensor/cpu.h"

namespace genudc::conv3d_detail {

namespace {

// out_n (M, S) = A @ in_n (K, S) for every item (A[m][k] at m * a_row + k * a_col); scratch: the caller's.
PointwisePlan product_plan(const Conv3dShape& s, int M, int K, const float* in, const float* A, int64_t a_row,
                           int64_t a_col, const float* bias, float* out, bool accumulate) {
  PointwisePlan p;
  p.in = in, p.A = A, p.a_row = a_row, p.a_col = a_col, p.bias = bias, p.out = out;
  p.N = s.N, p.M = M, p.K = K, p.S = int64_t(s.D) * s.H * s.W, p.accumulate = accumulate;
  p.narrow = int64_t(K) * kPointwiseTile * 4 > l1d_cache_bytes() / 2;
  return p;
}
void run_product(Isa isa, PointwisePlan p) {
  Workspace scratch(pointwise_scratch_floats(p.M, p.K) * omp_get_max_threads());
  p.scratch = scratch.data;
  if (isa == Isa::avx512)
    conv3d_pointwise_avx512(p);
  else
    conv3d_pointwise_avx2(p);
}
// The backward-data's plan: gx_n (Cin, S) = w^T @ gy_n (Cout, S), w^T[c][o] = w[o][c].
PointwisePlan bwd_data_plan(const Conv3dShape& s, const float* gy, const float* w, float* gx, bool overwrite) {
  return product_plan(s, s.Cin, s.Cout, gy, w, 1, s.Cin, nullptr, gx, !overwrite);
}

// Tasks of the backward-weights: up to kMaxTasks (enough for the thread counts here), and at least
// kMinChunksPerTask chunks each: a task zeroes, fills and hands over its whole part (one chunk per task
// made that traffic 3x the operands' at 128 -> 64 16^3).
constexpr int kMaxTasks = 16, kMinChunksPerTask = 4;

}  // namespace

void pointwise_fwd_simd(Isa isa, const Conv3dShape& s, const float* x, const float* w, const float* b, float* y) {
  run_product(isa, product_plan(s, s.Cout, s.Cin, x, w, s.Cin, 1, b, y, false));
}

void pointwise_bwd_data_simd(Isa isa, const Conv3dShape& s, const float* gy, const float* w, float* gx, bool overwrite) {
  run_product(isa, bwd_data_plan(s, gy, w, gx, overwrite));
}

namespace {
// The backward-weights' plan (part and scratch: the caller's; part_floats its part's size).
PointwiseWgradPlan wgrad_plan(Isa isa, const Conv3dShape& s, const float* x, const float* gy, int64_t* part_floats) {
  const int VB = vector_floats(isa == Isa::avx512);
  PointwiseWgradPlan p;
  p.x = x, p.gy = gy, p.N = s.N, p.Cin = s.Cin, p.Cout = s.Cout, p.S = int64_t(s.D) * s.H * s.W;
  p.chunk = int(std::min<int64_t>(p.S >= kPointwiseLongGrid ? kPointwiseLongChunk : kPointwiseChunk, p.S));
  p.items = std::max(1, kPointwiseChunk / ((p.chunk + 15) / 16 * 16));  // short rows: whole items per chunk
  p.tasks = int(std::clamp<int64_t>(p.chunks() / kMinChunksPerTask, 1, kMaxTasks));
  *part_floats = int64_t(s.Cout) * s.Cin * VB * p.tasks;
  return p;
}
}  // namespace

void pointwise_bwd_weights_simd(Isa isa, const Conv3dShape& s, const float* x, const float* gy, float* gw) {
  int64_t part_floats = 0;
  PointwiseWgradPlan p = wgrad_plan(isa, s, x, gy, &part_floats);
  Workspace part(part_floats), scratch(pointwise_wgrad_scratch_floats(p) * omp_get_max_threads());
  p.part = part.data, p.scratch = scratch.data;
  if (isa == Isa::avx512)
    conv3d_pointwise_wgrad_avx512(p, gw);
  else
    conv3d_pointwise_wgrad_avx2(p, gw);
}

void pointwise_bwd_simd(Isa isa, const Conv3dShape& s, const float* x, const float* gy, const float* w, float* gx,
                        bool overwrite, float* gw) {
  int64_t part_floats = 0;
  PointwiseWgradPlan p = wgrad_plan(isa, s, x, gy, &part_floats);
  PointwisePlan dp = bwd_data_plan(s, gy, w, gx, overwrite);
  Workspace part(part_floats), scratch(pointwise_wgrad_scratch_floats(p) * omp_get_max_threads()),
      data_scratch(pointwise_scratch_floats(dp.M, dp.K) * omp_get_max_threads());
  p.part = part.data, p.scratch = scratch.data, dp.scratch = data_scratch.data;
  if (isa == Isa::avx512)
    conv3d_pointwise_bwd_avx512(p, dp, gw);
  else
    conv3d_pointwise_bwd_avx2(p, dp, gw);
}

}  // namespace genudc::conv3d_detail
