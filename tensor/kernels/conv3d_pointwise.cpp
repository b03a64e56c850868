// The pointwise conv3d (conv3d_pointwise.h): shapes to plans, workspace from the caching allocator, the ISA's
// kernel; and the dispatcher's pointwise passes in a given precision (pointwise_fwd / _bwd_data / _bwd_weights).
#include "conv3d_pointwise.h"

#include <omp.h>

#include <algorithm>

#include "conv3d_pack.h"
#include "gemm.h"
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

// One fp32 GEMM of the pointwise shape (alpha 1) for the ISA. On one thread below kSerialWork, as gemm()
// (the same bits on any thread count): the backward-weights runs one GEMM per batch item, and at the
// latent grids each is 1-2 MFLOP with 2 parallel regions, 16 a call at N = 8. (The bf16 passes are one
// region a call: conv3d_pointwise_bf16.cpp.)
static void pointwise_gemm(Isa isa, bool trans_a, bool trans_b, int64_t M, int64_t N, int64_t K, const float* A, int64_t lda,
                    const float* B, int64_t ldb, float beta, float* C, int64_t ldc) {
  const SerialIfSmall serial(2.0 * double(M) * double(N) * double(K));
  gemm_simd(isa, trans_a, trans_b, M, N, K, 1.f, A, lda, B, ldb, beta, C, ldc);
}

// Batch items of a pointwise conv run in parallel, one GEMM per thread, when each item's GEMM is below
// kSerialWork: a product that small takes a few microseconds, about what its own parallel region
// costs (the qkv and projection 1x1 convs at the 4^3 latent, 8 regions per call before). Each GEMM
// gives the same bits on any thread count (every C tile has one owner), so this changes no bits.
// Also with at least two items per thread, whatever their size: split inside, the GEMMs of the paper-64
// diffusion U-Net's skips at 8^3 N = 16 (512 columns, 2 regions each) ran slower on 2 threads than on 1
// (session 12, quiet, `genudc bench ops --split --only 'conv3d_k1_64-128_8^3_n16'`: forward 1.69 ms on 2
// threads, 0.83 on 1).
static bool items_in_parallel(const Conv3dShape& s, int64_t M, int64_t N, int64_t K) {
  return s.N > 1 && (2.0 * double(M) * double(N) * double(K) < kSerialWork || s.N >= 2 * omp_get_max_threads());
}

// y_n (Cout, S) = w (Cout, Cin) @ x_n (Cin, S) + b (fp32 on the grids it takes: conv3d_pointwise.h)
void pointwise_fwd(Isa isa, Precision prec, const Conv3dShape& s, const float* x, const float* w, const float* b, float* y) {
  if (prec == Precision::bf16) return pointwise_fwd_bf16(s, x, w, b, y);
  if (pointwise_product_accepts(s)) return pointwise_fwd_simd(isa, s, x, w, b, y);
  const int64_t S = int64_t(s.D) * s.H * s.W;
#pragma omp parallel for schedule(static) if (items_in_parallel(s, s.Cout, S, s.Cin))
  for (int n = 0; n < s.N; ++n) {
    float* yn = y + n * s.Cout * S;
    if (b) {
      for (int oc = 0; oc < s.Cout; ++oc) std::fill(yn + oc * S, yn + (oc + 1) * S, b[oc]);
    }
    pointwise_gemm(isa, false, false, s.Cout, S, s.Cin, w, s.Cin, x + n * s.Cin * S, S, b ? 1.f : 0.f, yn, S);
  }
}

// gx_n (Cin, S) += w^T @ gy_n (Cout, S)   (= when overwrite)
void pointwise_bwd_data(Isa isa, Precision prec, const Conv3dShape& s, const float* gy, const float* w, float* gx,
                        bool overwrite) {
  if (prec == Precision::bf16) return pointwise_bwd_data_bf16(s, gy, w, gx, overwrite);
  if (pointwise_product_accepts(s)) return pointwise_bwd_data_simd(isa, s, gy, w, gx, overwrite);
  const int64_t S = int64_t(s.D) * s.H * s.W;
  const float beta = overwrite ? 0.f : 1.f;
#pragma omp parallel for schedule(static) if (items_in_parallel(s, s.Cin, S, s.Cout))
  for (int n = 0; n < s.N; ++n)
    pointwise_gemm(isa, true, false, s.Cin, S, s.Cout, w, s.Cin, gy + n * s.Cout * S, S, beta, gx + n * s.Cin * S, S);
}

// gw (Cout, Cin) += sum_n gy_n (Cout, S) @ x_n^T (bf16, and fp32 on short rows: bwd_weights_simd)
void pointwise_bwd_weights(Isa isa, Precision prec, const Conv3dShape& s, const float* x, const float* gy, float* gw) {
  if (prec == Precision::bf16) return pointwise_bwd_weights_bf16(s, x, gy, gw);
  const int64_t S = int64_t(s.D) * s.H * s.W;
  for (int n = 0; n < s.N; ++n)
    pointwise_gemm(isa, false, true, s.Cout, s.Cin, S, gy + n * s.Cout * S, S, x + n * s.Cin * S, S, 1.f, gw, s.Cin);
}

}  // namespace genudc::conv3d_detail
