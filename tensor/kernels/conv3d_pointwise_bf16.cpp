// The pointwise 1x1x1 conv3d in bf16 (conv3d_pointwise.h; baseline flags, the products in the bf16 GEMM's
// vdpbf16ps tiles, gemm_avx512bf16.cpp). The bits are those of one bf16 GEMM per batch item (gemm_bf16:
// same pairs, same panels and row tiles, each C tile summed over the whole K), but a call is one
// parallel region, and B is packed per task (16 lanes at a time, pack_b_avx512bf16) into a per-thread
// buffer that the task's tiles read at once, not per item into a grid-sized buffer read back later. The
// GEMM per item packed A again for every item and opened 3 regions (48 a call at N = 16; paper-64
// diffusion, 1 thread: 128 -> 64 16^3 N = 16 forward 0.86x the fp32 GEMM's speed, now 1.11-1.25x).
#include <omp.h>

#include <algorithm>

#include "conv3d_pointwise.h"
#include "gemm_bf16_plan.h"
#include "tensor/profiler.h"
#include "tensor/tensor.h"

namespace genudc::conv3d_detail {

using gemm_detail::GemmBf16Plan;
using gemm_detail::kBf16Panel;

namespace {

// Voxels per forward / backward-data task: 256, halved while that leaves fewer than 4 tasks per thread
// (1 thread, CPU time, forward 128 -> 128 8^3 N = 16: 1.48-1.55x fp32 from 64 to 512 voxels, 1.18x at
// 32). Any multiple of the panel width gives the same bits.
int64_t chunk_voxels(int N, int64_t S) {
  int64_t chunk = 8 * kBf16Panel;
  while (chunk > kBf16Panel && N * ((S + chunk - 1) / chunk) < 4 * omp_get_max_threads()) chunk /= 2;
  return chunk;
}

uint32_t* pairs_in(Tensor& t) { return reinterpret_cast<uint32_t*>(t.data()); }  // 4-byte items

// out_n (M, S) = A (M, K) @ in_n (K, S) + bias (bias given), or + beta * out_n; A[i][k] = A[i * lda + k],
// or A[k * lda + i] if trans_a. Task t: item t / chunks, voxels [j0, j0 + chunk) of it.
void product_bf16(bool trans_a, const float* A, int64_t lda, int64_t M, int64_t K, int N, int64_t S, const float* in,
                  const float* bias, float beta, float* out) {
  const int64_t K2 = (K + 1) / 2, chunk = chunk_voxels(N, S), chunks = (S + chunk - 1) / chunk;
  Tensor ap = Tensor::empty(Shape{M * K2}), bp = Tensor::empty(Shape{K2 * chunk * omp_get_max_threads()});
  Tensor at = trans_a ? Tensor::empty(Shape{M * K}) : Tensor();  // A (M, K) copied out of A^T first
  uint32_t* a_pairs = pairs_in(ap);
  float* a_t = trans_a ? at.data() : nullptr;
  const profiler::Region region("conv3d.pointwise_bf16");
#pragma omp parallel firstprivate(region)
  {
    if (trans_a) {  // 16 rows of A at a time: each k reads one cache line of A^T (the item-wise pairing of
                    // pack_a_row read K lines a row, 1 KiB apart at 256 -> 768 4^3: 0.2-0.4 ms a call)
#pragma omp for schedule(static)
      for (int64_t i0 = 0; i0 < M; i0 += 16)
        for (int64_t k = 0; k < K; ++k)
          for (int64_t i = i0; i < std::min(M, i0 + 16); ++i) a_t[i * K + k] = A[k * lda + i];
    }
#pragma omp for schedule(static)
    for (int64_t i = 0; i < M; ++i)
      gemm_detail::pack_a_row(false, K, trans_a ? a_t : A, trans_a ? K : lda, K2, i, a_pairs);
    uint32_t* b_pairs = pairs_in(bp) + omp_get_thread_num() * K2 * chunk;  // (chunk panels, K2, NR)
#pragma omp for schedule(static)
    for (int64_t t = 0; t < N * chunks; ++t) {
      const int64_t n = t / chunks, j0 = t % chunks * chunk, cols = std::min(chunk, S - j0);
      float* c = out + n * M * S + j0;  // (M, cols), row stride S
      if (bias) {
        for (int64_t i = 0; i < M; ++i) std::fill(c + i * S, c + i * S + cols, bias[i]);
      }
      gemm_detail::pack_b_avx512bf16(cols, K, in + n * K * S + j0, S, K2, b_pairs);
      GemmBf16Plan p;
      p.M = M, p.N = cols, p.K2 = K2, p.Ap = a_pairs, p.Bp = b_pairs;
      p.beta = bias ? 1.f : beta, p.C = c, p.ldc = S;
      for (int64_t u = 0; u < gemm_detail::bf16_tasks(p); ++u) gemm_detail::gemm_avx512bf16_task(p, u);
    }
  }
}

}  // namespace

void pointwise_fwd_bf16(const Conv3dShape& s, const float* x, const float* w, const float* b, float* y) {
  const int64_t S = int64_t(s.D) * s.H * s.W;
  product_bf16(false, w, s.Cin, s.Cout, s.Cin, s.N, S, x, b, 0.f, y);
}

void pointwise_bwd_data_bf16(const Conv3dShape& s, const float* gy, const float* w, float* gx, bool overwrite) {
  const int64_t S = int64_t(s.D) * s.H * s.W;
  product_bf16(true, w, s.Cin, s.Cin, s.Cout, s.N, S, gy, nullptr, overwrite ? 0.f : 1.f, gx);
}

// gw (Cout, Cin) += gy_n (Cout, S) @ x_n^T for n = 0, 1, ... in turn, each C tile over the whole S of an
// item (the bits of a GEMM per item with beta 1). In phases of a few items: A = gy of the phase's items is
// packed first (at most kPhaseBytes, so it stays in L2: at 16^3 a phase is one item, at 4^3 the whole
// batch), then a task takes a panel of 32 input channels and some of its row tiles, and packs that panel
// of each x_n of the phase in turn.
void pointwise_bwd_weights_bf16(const Conv3dShape& s, const float* x, const float* gy, float* gw) {
  constexpr int64_t kPhaseBytes = 512 << 10;
  const int64_t S = int64_t(s.D) * s.H * s.W, K2 = (S + 1) / 2, M = s.Cout, Cin = s.Cin;
  const int64_t panels = (Cin + kBf16Panel - 1) / kBf16Panel, blocks = gemm_detail::bf16_b_transposed_blocks(kBf16Panel, K2);
  const int64_t phase_items = std::clamp<int64_t>(kPhaseBytes / (4 * M * K2), 1, s.N);
  GemmBf16Plan shape;
  shape.M = M;
  const int64_t row_tiles = gemm_detail::bf16_row_tiles(shape);
  const int threads = omp_get_max_threads();
  // row tiles split into groups when there are fewer panels than 2 per thread (each group packs the panel)
  const int64_t groups = std::min(row_tiles, std::max<int64_t>(1, (2 * threads + panels - 1) / panels));
  Tensor ap = Tensor::empty(Shape{phase_items * M * K2}), bp = Tensor::empty(Shape{K2 * kBf16Panel * threads});
  uint32_t* a_pairs = pairs_in(ap);
  const profiler::Region region("conv3d.pointwise_bf16");
#pragma omp parallel firstprivate(region)
  {
    uint32_t* b_pairs = pairs_in(bp) + omp_get_thread_num() * K2 * kBf16Panel;  // (1, K2, NR)
    for (int64_t n0 = 0; n0 < s.N; n0 += phase_items) {
      const int64_t items = std::min<int64_t>(phase_items, s.N - n0);
      const float* gy0 = gy + n0 * M * S;
#pragma omp for schedule(static)
      for (int64_t t = 0; t < items * M; ++t)  // row t % M of item n0 + t / M
        gemm_detail::pack_a_row(false, S, gy0 + t / M * M * S, S, K2, t % M, a_pairs + t / M * M * K2);
#pragma omp for schedule(static)
      for (int64_t t = 0; t < panels * groups; ++t) {
        const int64_t j0 = t / groups * kBf16Panel, g = t % groups;
        const int64_t r0 = g * row_tiles / groups, r1 = (g + 1) * row_tiles / groups;
        for (int64_t i = 0; i < items; ++i) {
          const float* xn = x + ((n0 + i) * Cin + j0) * S;  // rows j0 .. of x_n (Cin, S)
          for (int64_t u = 0; u < blocks; ++u) gemm_detail::pack_b_transposed_block(Cin - j0, S, xn, S, K2, u, b_pairs);
          GemmBf16Plan p;
          p.M = M, p.N = std::min<int64_t>(kBf16Panel, Cin - j0), p.K2 = K2;
          p.Ap = a_pairs + i * M * K2, p.Bp = b_pairs, p.beta = 1.f, p.C = gw + j0, p.ldc = Cin;
          for (int64_t r = r0; r < r1; ++r) gemm_detail::gemm_avx512bf16_task(p, r);  // panel 0 of p, row tile r
        }
      }
    }
  }
}

}  // namespace genudc::conv3d_detail
