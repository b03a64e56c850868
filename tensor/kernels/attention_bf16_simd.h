// The bf16 products of the fused attention (AttentionSimd<avx512bw, Bf16Products>, attention_simd.h):
// vdpbf16ps on bf16 pairs, fp32 accumulation. The operands come as pairs along the reduced index
// (channels for S = Q^T K and dP = GO^T V, tokens for the others, attention_plan.h); P and dS, made in
// fp32 by the softmax, are rounded into the per-thread pair buffer before each product: along keys
// (a row of bf16 is already pairs) for P V and dS K, across queries (pairs of rows) for P^T GO and
// dS^T Q. Only attention_avx512bf16.cpp (built with -mavx512bf16) includes this.
#pragma once
#include <immintrin.h>

#include "attention_simd.h"
#include "bf16_avx512.h"

namespace genudc::attention_detail {

struct Bf16Products {
  static constexpr int VB = 16, MR = 6, BLK = kAttnBlock;
  static_assert(BLK % MR == 0 && BLK % (2 * VB) == 0, "blocks must hold whole register tiles and pairs");

  // C (M, N) (+)= A (M, K2 pairs) @ Bm (K2 pairs, N): A[i][kk] = a[i * ars + kk * acs], Bm and C
  // row-major (ldb, ldc). M % MR == 0, N % VB == 0. Register tile MR x NV vectors.
  template <int NV>
  static void mm_tile(int64_t K2, const uint32_t* a, int64_t ars, int64_t acs, const uint32_t* bm, int64_t ldb,
                      float* c, int64_t ldc, bool accumulate) {
    __m512 acc[MR][NV];
    for (int r = 0; r < MR; ++r)
      for (int v = 0; v < NV; ++v) acc[r][v] = accumulate ? _mm512_loadu_ps(c + r * ldc + v * VB) : _mm512_setzero_ps();
    for (int64_t kk = 0; kk < K2; ++kk) {
      __m512bh b_vec[NV];
      for (int v = 0; v < NV; ++v) b_vec[v] = reinterpret_cast<__m512bh>(_mm512_loadu_si512(bm + kk * ldb + v * VB));
      for (int r = 0; r < MR; ++r) {
        const __m512bh a_bcast = reinterpret_cast<__m512bh>(_mm512_set1_epi32(int(a[r * ars + kk * acs])));
        for (int v = 0; v < NV; ++v) acc[r][v] = _mm512_dpbf16_ps(acc[r][v], a_bcast, b_vec[v]);
      }
    }
    for (int r = 0; r < MR; ++r)
      for (int v = 0; v < NV; ++v) _mm512_storeu_ps(c + r * ldc + v * VB, acc[r][v]);
  }
  static void mm(int64_t M, int64_t N, int64_t K2, const uint32_t* a, int64_t ars, int64_t acs, const uint32_t* bm,
                 int64_t ldb, float* c, int64_t ldc, bool accumulate) {
    register_tiles<MR, VB>(M, N, [&](auto nv, int64_t i, int64_t j) {
      mm_tile<decltype(nv)::value>(K2, a + i * ars, ars, acs, bm + j, ldb, c + i * ldc + j, ldc, accumulate);
    });
  }

  static const uint32_t* block(const AttnPlan& p, const uint32_t* x, int b, int64_t t0) {
    return token_block(p, x, b, t0, p.Dpad / 2);
  }
  // token pairs (t0 / 2.., Dpad) of batch b
  static const uint32_t* tokens(const AttnPlan& p, const uint32_t* x, int b, int64_t t0) {
    return x + (int64_t(b) * p.Tpad + t0) / 2 * p.Dpad;
  }
  // (BLK, BLK) fp32 -> (BLK, BLK / 2) pairs along a row (bf16_from_float's bits, 16 at a time:
  // bf16_avx512.h; the AVX2 loop took 5 % of a 512-token, 32-channel call, perf, 1 thread)
  static uint32_t* row_pairs(const float* m, uint32_t* dst) {
    uint16_t* d = reinterpret_cast<uint16_t*>(dst);
    for (int i = 0; i < BLK * BLK; i += VB) {
      const __m512i r = bf16_round16(_mm512_loadu_si512(m + i));
      _mm256_storeu_si256(reinterpret_cast<__m256i*>(d + i), _mm512_cvtepi32_epi16(r));  // each < 2^16
    }
    return dst;
  }
  // (BLK, BLK) fp32 -> (BLK / 2, BLK) pairs of rows: dst[r2][j] = (m[2 r2][j], m[2 r2 + 1][j])
  static uint32_t* column_pairs(const float* m, uint32_t* dst) {
    for (int r2 = 0; r2 < BLK / 2; ++r2)
      for (int j = 0; j < BLK; j += VB)
        bf16_pairs16(m + 2 * r2 * BLK + j, m + (2 * r2 + 1) * BLK + j, __mmask16(0xffff), dst + r2 * BLK + j);
    return dst;
  }

  static void scores(const AttnPlan& p, int b, int64_t i0, int64_t j0, float* s, void*) {
    mm(BLK, BLK, p.Dpad / 2, block(p, p.qp, b, i0), 1, BLK, block(p, p.kp, b, j0), BLK, s, BLK, false);
  }
  static void dp(const AttnPlan& p, int b, int64_t i0, int64_t j0, float* dp, void*) {
    mm(BLK, BLK, p.Dpad / 2, block(p, p.gop, b, i0), 1, BLK, block(p, p.vp, b, j0), BLK, dp, BLK, false);
  }
  static void pv(const AttnPlan& p, int b, int64_t j0, const float* pm, float* o, void* ws) {
    const uint32_t* pp = row_pairs(pm, static_cast<uint32_t*>(ws));
    mm(BLK, p.Dpad, BLK / 2, pp, BLK / 2, 1, tokens(p, p.vtp, b, j0), p.Dpad, o, p.Dpad, true);
  }
  static void grads(const AttnPlan& p, int b, int64_t i0, int64_t j0, const float* pm, const float* ds, float* dqt,
                    void* ws) {
    const int64_t D = p.Dpad, row0 = (b * p.Tpad + i0) * D, key0 = (b * p.Tpad + j0) * D, half = int64_t(BLK) * BLK / 2;
    uint32_t* buf = static_cast<uint32_t*>(ws);
    mm(BLK, D, BLK / 2, column_pairs(pm, buf), 1, BLK, tokens(p, p.gotp, b, i0), D, p.dvt + key0, D, true);
    mm(BLK, D, BLK / 2, column_pairs(ds, buf), 1, BLK, tokens(p, p.qtp, b, i0), D, p.dkt + key0, D, true);
    mm(BLK, D, BLK / 2, row_pairs(ds, buf + half), BLK / 2, 1, tokens(p, p.ktp, b, j0), D, dqt + row0, D, true);
  }
};

}  // namespace genudc::attention_detail
