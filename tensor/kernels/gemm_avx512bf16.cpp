// bf16 GEMM driver (vdpbf16ps) for CPUs with AVX512-BF16: built with the AVX-512 flags plus
// -mavx512bf16, run only where has_avx512_bf16() (bf16.h). C (M, N) = alpha * A @ B + beta * C on the
// packed pairs of gemm_bf16_plan.h. Register tile: up to 12 rows x 32 columns (24 fp32 accumulators) over
// the whole K; one task per (panel, row tile), panel-major, each C tile one owner, so the bits do not depend
// on the thread count. Same structure as the fp32 driver (gemm_simd.h).
#include <immintrin.h>

#include "bf16_avx512.h"
#include "gemm_bf16_plan.h"
#include "tensor/profiler.h"

namespace genudc::gemm_detail {

namespace {

constexpr int kMR = kBf16Rows, kVB = 16, kNR = kBf16Panel;

template <int R>
void tile(const GemmBf16Plan& p, int64_t i0, int64_t jp) {
  const int64_t j0 = jp * kNR, nr = p.N - j0 < kNR ? p.N - j0 : kNR;
  const uint32_t* bp = p.Bp + jp * p.K2 * kNR;
  const uint32_t* a = p.Ap + i0 * p.K2;
  __m512 acc[R][2];
  for (int r = 0; r < R; ++r) acc[r][0] = acc[r][1] = _mm512_setzero_ps();
  for (int64_t kk = 0; kk < p.K2; ++kk) {
    const __m512bh b0 = reinterpret_cast<__m512bh>(_mm512_load_si512(bp + kk * kNR));
    const __m512bh b1 = reinterpret_cast<__m512bh>(_mm512_load_si512(bp + kk * kNR + kVB));
    for (int r = 0; r < R; ++r) {
      const __m512bh ab = reinterpret_cast<__m512bh>(_mm512_set1_epi32(int(a[r * p.K2 + kk])));
      acc[r][0] = _mm512_dpbf16_ps(acc[r][0], ab, b0);
      acc[r][1] = _mm512_dpbf16_ps(acc[r][1], ab, b1);
    }
  }
  const __m512 alpha = _mm512_set1_ps(p.alpha), beta = _mm512_set1_ps(p.beta);
  for (int r = 0; r < R; ++r) {
    float* c = p.C + (i0 + r) * p.ldc + j0;
    for (int h = 0; h < 2; ++h) {
      const int64_t n = nr - h * kVB < 0 ? 0 : (nr - h * kVB > kVB ? kVB : nr - h * kVB);
      if (n == 0) continue;
      const __mmask16 m = __mmask16((1u << n) - 1u);
      __m512 v = _mm512_mul_ps(acc[r][h], alpha);
      if (p.beta != 0.f) v = _mm512_fmadd_ps(beta, _mm512_maskz_loadu_ps(m, c + h * kVB), v);
      _mm512_mask_storeu_ps(c + h * kVB, m, v);
    }
  }
}

template <int R>
void tile_rows(const GemmBf16Plan& p, int rows, int64_t i0, int64_t jp) {
  if constexpr (R > 1) {
    if (rows < R) return tile_rows<R - 1>(p, rows, i0, jp);
  }
  tile<R>(p, i0, jp);
}

}  // namespace

void gemm_avx512bf16_task(const GemmBf16Plan& p, int64_t t) {
  const int64_t row_tiles = bf16_row_tiles(p), rows = (p.M + row_tiles - 1) / row_tiles;
  const int64_t jp = t / row_tiles, i0 = (t % row_tiles) * rows;
  if (i0 < p.M) tile_rows<kMR>(p, int(p.M - i0 < rows ? p.M - i0 : rows), i0, jp);
}

void pack_b_avx512bf16(int64_t N, int64_t K, const float* B, int64_t ldb, int64_t K2, uint32_t* Bp) {
  for (int64_t jp = 0; jp * kNR < N; ++jp)
    for (int64_t kk = 0; kk < K2; ++kk) {
      const float* lo = B + 2 * kk * ldb + jp * kNR;
      const bool has_hi = 2 * kk + 1 < K;
      uint32_t* dst = Bp + (jp * K2 + kk) * kNR;
      for (int h = 0; h < 2; ++h) {  // columns past N: masked off, rounded 0 = 0
        const int64_t n = N - jp * kNR - h * kVB;
        const __mmask16 m = n >= kVB ? __mmask16(0xffff) : n > 0 ? __mmask16((1u << n) - 1u) : __mmask16(0);
        bf16_pairs16(lo + h * kVB, has_hi ? lo + ldb + h * kVB : nullptr, m, dst + h * kVB);
      }
    }
}

void gemm_avx512bf16(const GemmBf16Plan& p) {
  const int64_t tasks = bf16_tasks(p);
  const profiler::Region region("gemm.bf16");
#pragma omp parallel for schedule(guided) firstprivate(region)  // each C tile has one owner
  for (int64_t t = 0; t < tasks; ++t) gemm_avx512bf16_task(p, t);
}

}  // namespace genudc::gemm_detail
