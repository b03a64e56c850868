// GEMM SIMD driver over the xsimd Arch (instantiated in gemm_avx512.cpp / gemm_avx2.cpp).
// C (M, N) = alpha * op(A) @ op(B) + beta * C. op(B) is read in NR-wide panels, straight from B when
// it is not transposed and the panel is full, else from the packed copy Bp (gemm_fast.cpp). Register
// tile: MR rows x NR = 2 vectors; the accumulators stay in registers over the whole K. Each C tile
// is owned by one task.
#pragma once
#include <cstdint>
#include <xsimd/xsimd.hpp>

#include "gemm_plan.h"
#include "tensor/profiler.h"

namespace genudc::gemm_detail {

template <class Arch>
struct GemmSimd {
  using B = xsimd::batch<float, Arch>;
  static constexpr int VB = int(B::size), NR = 2 * VB, MR = VB == 16 ? 12 : 6;

  template <int R>
  static void tile(const GemmPlan& p, int64_t i0, int64_t jp) {
    const int64_t j0 = jp * NR, nr = p.N - j0 < NR ? p.N - j0 : NR;
    const bool from_b = p.direct && nr == NR;
    const float* bp = from_b ? p.B + j0 : p.Bp + jp * p.K * NR;
    const int64_t bstride = from_b ? p.ldb : NR;
    // op(A)[i][k]: A[i * lda + k], or A[k * lda + i] when trans_a
    const int64_t a_row = p.trans_a ? 1 : p.lda, a_col = p.trans_a ? p.lda : 1;
    const float* a = p.A + i0 * a_row;
    B acc[R][2];
    for (int r = 0; r < R; ++r) acc[r][0] = acc[r][1] = B(0.f);
    for (int64_t k = 0; k < p.K; ++k) {
      const B b0 = B::load_unaligned(bp + k * bstride), b1 = B::load_unaligned(bp + k * bstride + VB);
      for (int r = 0; r < R; ++r) {
        const B a_bcast(a[r * a_row + k * a_col]);
        acc[r][0] = xsimd::fma(a_bcast, b0, acc[r][0]);
        acc[r][1] = xsimd::fma(a_bcast, b1, acc[r][1]);
      }
    }
    for (int r = 0; r < R; ++r) {
      float* c = p.C + (i0 + r) * p.ldc + j0;
      acc[r][0] *= B(p.alpha);
      acc[r][1] *= B(p.alpha);
      if (nr == NR) {
        for (int h = 0; h < 2; ++h) {
          B v = acc[r][h];
          if (p.beta != 0.f) v = xsimd::fma(B(p.beta), B::load_unaligned(c + h * VB), v);
          v.store_unaligned(c + h * VB);
        }
      } else {
        alignas(64) float t[NR];
        acc[r][0].store_aligned(t);
        acc[r][1].store_aligned(t + VB);
        for (int64_t j = 0; j < nr; ++j) c[j] = p.beta != 0.f ? t[j] + p.beta * c[j] : t[j];
      }
    }
  }

  template <int R>
  static void tile_rows(const GemmPlan& p, int rows, int64_t i0, int64_t jp) {
    if constexpr (R > 1) {
      if (rows < R) return tile_rows<R - 1>(p, rows, i0, jp);
    }
    tile<R>(p, i0, jp);
  }

  // Tasks: (panel, row tile), panel-major so a thread walks down one B panel (kept in L2).
  static void run(const GemmPlan& p) {
    const int64_t panels = (p.N + NR - 1) / NR, row_tiles = (p.M + MR - 1) / MR;
    const profiler::Region region("gemm");  // a span per thread (profiler.h)
#pragma omp parallel for schedule(guided) firstprivate(region)  // tolerates a preempted thread (each C tile has one owner)
    for (int64_t t = 0; t < panels * row_tiles; ++t) {
      const int64_t jp = t / row_tiles, i0 = (t % row_tiles) * MR;
      tile_rows<MR>(p, int(p.M - i0 < MR ? p.M - i0 : MR), i0, jp);
    }
  }
};

}  // namespace genudc::gemm_detail
