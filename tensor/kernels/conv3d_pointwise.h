// Internal to the conv3d dispatcher (conv3d_fast.cpp): the pointwise 1x1x1 conv (stride 1, no padding;
// the skip connections and the attention's qkv / projection) in fp32, straight on NCDHW with the voxels
// of a batch item in the vector lanes, no repacking. Per batch item it is a product over channels,
//   forward        y_n (Cout, S) = w (Cout, Cin) @ x_n (Cin, S) + b
//   backward-data  gx_n (Cin, S) += w^T @ gy_n (Cout, S)        (= with overwrite)
//   backward-wts   gw (Cout, Cin) += sum_n gy_n @ x_n^T
// The GEMM these were before read op(B) = x_n in 32-column panels down rows S floats apart (one page per
// channel at 64^3: 20-25 GFLOP/s at 96 -> 32 64^3); here a tile of 64 voxels x 6 output rows reads its
// Cin input rows once from L1. Every output element is summed by one task in a fixed order, and the
// backward-weights' partial sums come from a fixed chunking of the voxels (from the shape only), so the
// bits do not depend on the thread count.
#pragma once
#include <cstdint>

#include "conv3d.h"

namespace genudc::conv3d_detail {

// out_n (M, S) = A (M, K) @ in_n (K, S) (+ bias (M) when not accumulating; += out when accumulating),
// A[m][k] = A[m * a_row + k * a_col] (the forward's w, or the backward-data's w^T without a copy).
struct PointwisePlan {
  const float* in = nullptr;  // (N, K, S)
  const float* A = nullptr;
  int64_t a_row = 0, a_col = 0;
  const float* bias = nullptr;
  float* out = nullptr;  // (N, M, S)
  int N = 0, M = 0, K = 0;
  int64_t S = 0;
  bool accumulate = false;
  bool narrow = false;       // K rows of a kPointwiseTile-voxel column would fill over half of L1: half as wide
  float* scratch = nullptr;  // per thread, pointwise_scratch_floats(M, K) each: the last tile of a row
};

// gw (Cout, Cin) += sum over n and voxels of gy (N, Cout, S) x (N, Cin, S), in chunks: `chunk` voxels of
// one item (S > chunk), or `items` whole items of S voxels (short rows: the 4^3 latent). Task t takes
// chunks [t * C / tasks, (t + 1) * C / tasks) of the C chunks and sums them into part[t] (Cout, Cin, VB),
// zeroed by the task; then gw += the tasks' parts in order.
struct PointwiseWgradPlan {
  const float* x = nullptr;
  const float* gy = nullptr;
  int N = 0, Cin = 0, Cout = 0;
  int64_t S = 0;
  int chunk = 0, items = 1, tasks = 1;
  float* part = nullptr;     // (tasks, Cout, Cin, VB)
  float* scratch = nullptr;  // per thread, pointwise_wgrad_scratch_floats: chunks ending inside a vector
  int64_t chunks() const { return items > 1 ? (N + items - 1) / items : N * ((S + chunk - 1) / chunk); }
};

// Positions per forward tile and per backward-weights chunk (multiples of 16): kPointwiseLongChunk on grids
// of at least kPointwiseLongGrid voxels. There a chunk reads Cin + Cout rows, each from its own page at 64^3;
// 1 KiB rows (256 positions) streamed at ~10 GB/s. Session 16, 2 threads, SCHED_FIFO bursts (`rt_ab.sh`,
// fp32 bwdw ms, 256 / 1024 / 4096 positions; docs/kernels.md "Session 16: the VAE's few-channel convs"): far
// (299-346 ns) 64 -> 32 64^3 10.4 / 5.9 / 5.35, 96 -> 32 64^3 13.1 / 7.3 / 7.0, 48 -> 16 32^3 N = 4 1.71 / 1.07 /
// 0.85, 32 -> 64 32^3 1.13 / 0.61 / 0.67; near (79-81 ns, 1024 / 2048 / 4096) 5.77 / 5.66 / 5.26, 7.70 / 8.36 /
// 7.50, 1.01 / 0.99 / 0.91, 0.50 / 0.59 / 0.63. Smaller grids keep 256 (their chunks, tasks and bits).
constexpr int kPointwiseTile = 64;
constexpr int kPointwiseChunk = 256, kPointwiseLongChunk = 4096;
constexpr int64_t kPointwiseLongGrid = 32 * 32 * 32;
inline int64_t pointwise_scratch_floats(int M, int K) { return int64_t(M + K) * kPointwiseTile; }
inline int64_t pointwise_wgrad_scratch_floats(const PointwiseWgradPlan& p) {
  return int64_t(p.Cin + p.Cout) * p.items * ((p.chunk + 15) / 16 * 16);  // items padded to whole vectors (VB <= 16)
}

void conv3d_pointwise_avx512(const PointwisePlan& p);
void conv3d_pointwise_avx2(const PointwisePlan& p);
void conv3d_pointwise_wgrad_avx512(const PointwiseWgradPlan& p, float* gw);
void conv3d_pointwise_wgrad_avx2(const PointwiseWgradPlan& p, float* gw);
// The backward-weights p and the backward-data dp over the same gy in one pass (PointwiseSimd::wgrad_and_data).
void conv3d_pointwise_bwd_avx512(const PointwiseWgradPlan& p, const PointwisePlan& dp, float* gw);
void conv3d_pointwise_bwd_avx2(const PointwiseWgradPlan& p, const PointwisePlan& dp, float* gw);

// The backward-weights here only for at most kPointwiseWgradPairs (Cout, Cin) pairs: each task keeps a
// vector of partial sums per pair, whose traffic grows past the operands' above that (1 thread, CPU time:
// 1.7x the blocked kernel at 48 -> 16 32^3 N = 4, 1.05x at 96 -> 32 64^3, 0.6x at 128 -> 64 16^3).
constexpr int kPointwiseWgradPairs = 4096;
inline bool pointwise_wgrad_accepts(const Conv3dShape& s) { return int64_t(s.Cout) * s.Cin <= kPointwiseWgradPairs; }

// The forward and backward-data here where the per-item GEMM loses: grids of at least 32^3 voxels (its
// panels read rows S floats apart, a page per row) and latent grids below 8^3 (a small GEMM per item);
// between them the GEMM was 1.1-1.2x faster (128 -> 64 16^3, 256 -> 128 8^3; 1 thread, CPU time).
inline bool pointwise_product_accepts(const Conv3dShape& s) {
  const int64_t S = int64_t(s.D) * s.H * s.W;
  return S >= 32 * 32 * 32 || S < 8 * 8 * 8;
}

// The dispatcher's three entry points (conv3d_pointwise.cpp), fp32 on the given SIMD ISA.
void pointwise_fwd_simd(Isa isa, const Conv3dShape& s, const float* x, const float* w, const float* b, float* y);
void pointwise_bwd_data_simd(Isa isa, const Conv3dShape& s, const float* gy, const float* w, float* gx, bool overwrite);
void pointwise_bwd_weights_simd(Isa isa, const Conv3dShape& s, const float* x, const float* gy, float* gw);
// Both backward passes, the bits of pointwise_bwd_data_simd and pointwise_bwd_weights_simd (gw +=), gy read
// once: on grids of at least kPointwiseLongGrid voxels (whole items of columns per chunk), up to
// kPointwiseFusedPairs channel pairs (conv3d_fast.cpp conv3d_bwd_pointwise_takes: the measured rule).
constexpr int kPointwiseFusedPairs = 12288;
void pointwise_bwd_simd(Isa isa, const Conv3dShape& s, const float* x, const float* gy, const float* w, float* gx,
                        bool overwrite, float* gw);

// The same three in bf16 (conv3d_pointwise_bf16.cpp; only where has_avx512_bf16): operands rounded to
// bf16, fp32 accumulation, the bits of one bf16 GEMM (gemm_bf16) per batch item.
void pointwise_fwd_bf16(const Conv3dShape& s, const float* x, const float* w, const float* b, float* y);
void pointwise_bwd_data_bf16(const Conv3dShape& s, const float* gy, const float* w, float* gx, bool overwrite);
void pointwise_bwd_weights_bf16(const Conv3dShape& s, const float* x, const float* gy, float* gw);

// The pointwise passes in the given precision (conv3d_pointwise.cpp): bf16 -> the *_bf16 drivers; fp32 -> the
// NCDHW products where pointwise_product_accepts, else one fp32 GEMM per batch item.
void pointwise_fwd(Isa isa, Precision prec, const Conv3dShape& s, const float* x, const float* w, const float* b, float* y);
void pointwise_bwd_data(Isa isa, Precision prec, const Conv3dShape& s, const float* gy, const float* w, float* gx,
                        bool overwrite = false);
void pointwise_bwd_weights(Isa isa, Precision prec, const Conv3dShape& s, const float* x, const float* gy, float* gw);

}  // namespace genudc::conv3d_detail
