// The bf16 products of the fused attention (AttentionSimd<avx512bw, Bf16Products>, attention_simd.h):
// vdpbf16ps on bf16 pairs, fp32 accumulation. The operands come as pairs along the reduced index
// (channels for S = Q^T K and dP = GO^T V, tokens for the others, attention_plan.h); P and dS, made in
// fp32 by the softmax, are rounded straight into the per-thread pair buffer as the softmax makes them
// (put_p, put_grad_operands; no fp32 P or dS stored): along keys (a row of bf16 is already pairs) for
// P V and dS K, across queries (pairs of rows) for P^T GO and dS^T Q. For 96- and 64-token blocks
// (attention_plan.h). Only attention_avx512bf16.cpp (built with -mavx512bf16) includes this.
#pragma once
#include <immintrin.h>

#include "attention_simd.h"
#include "bf16_avx512.h"

namespace genudc::attention_detail {

template <int BLK_ = kAttnBlock>
struct Bf16Products {
  static constexpr int VB = 16, BLK = BLK_;
  static_assert(BLK % (2 * VB) == 0, "blocks must hold whole pairs");

  // rows of the register tile of NV vectors: 24 accumulators at 96-token blocks, 16 at 64 (the 2- and
  // 1-vector tiles of the 32-channel heads' P V and gradient products hide vdpbf16ps' latency too)
  template <int NV>
  static constexpr int rows() { return (BLK % 6 == 0 ? 6 : 4) * 4 / NV; }
  static_assert(BLK % rows<1>() == 0, "blocks must hold whole register tiles");

  // C (M, N) (+)= A (M, K2 pairs) @ Bm (K2 pairs, N): A[i][kk] = a[i * ars + kk * acs], Bm and C
  // row-major (ldb, ldc). M = BLK, N % VB == 0. Register tile rows<NV>() x NV vectors.
  template <int NV>
  static void mm_tile(int64_t K2, const uint32_t* a, int64_t ars, int64_t acs, const uint32_t* bm, int64_t ldb,
                      float* c, int64_t ldc, bool accumulate) {
    constexpr int MR = rows<NV>();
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
  // columns in 4-, then 2-, then 1-vector strips, each strip down all BLK rows
  static void mm(int64_t N, int64_t K2, const uint32_t* a, int64_t ars, int64_t acs, const uint32_t* bm, int64_t ldb,
                 float* c, int64_t ldc, bool accumulate) {
    auto strip = [&](auto nv, int64_t j) {
      constexpr int NV = decltype(nv)::value;
      for (int64_t i = 0; i < BLK; i += rows<NV>())
        mm_tile<NV>(K2, a + i * ars, ars, acs, bm + j, ldb, c + i * ldc + j, ldc, accumulate);
    };
    int64_t j = 0;
    for (; j + 4 * VB <= N; j += 4 * VB) strip(std::integral_constant<int, 4>{}, j);
    for (; j + 2 * VB <= N; j += 2 * VB) strip(std::integral_constant<int, 2>{}, j);
    for (; j < N; j += VB) strip(std::integral_constant<int, 1>{}, j);
  }

  static const uint32_t* block(const AttnPlan& p, const uint32_t* x, int b, int64_t t0) {
    return token_block(p, x, b, t0, p.Dpad / 2);
  }
  // token pairs (t0 / 2.., Dpad) of batch b
  static const uint32_t* tokens(const AttnPlan& p, const uint32_t* x, int b, int64_t t0) {
    return x + (int64_t(b) * p.Tpad + t0) / 2 * p.Dpad;
  }
  // exp(scale * s - m) as 2^t, t = s scale log2(e) - m log2(e): 2^(t - n), n = round(t), by Cephes' exp2f
  // polynomial (|t - n| <= 1/2, a few ulp), times 2^n by vscalefps; t >= -150 (-inf: 0). Half of
  // xsimd::exp's instructions: P is rounded to bf16 (2^-9) anyway.
  static __m512 exp_scaled(const __m512& s, float scale, float m) {
    constexpr float kLog2e = 1.4426950408889634f;
    // max(-150, t) returns its second operand when one is NaN: a NaN score stays NaN (the other order made it 0)
    const __m512 t = _mm512_max_ps(_mm512_set1_ps(-150.f),
                                   _mm512_fmsub_ps(s, _mm512_set1_ps(scale * kLog2e), _mm512_set1_ps(m * kLog2e)));
    const __m512 n = _mm512_roundscale_ps(t, _MM_FROUND_TO_NEAREST_INT | _MM_FROUND_NO_EXC);
    const __m512 f = _mm512_sub_ps(t, n);
    __m512 y = _mm512_set1_ps(1.535336188319500e-4f);
    for (const float c : {1.339887440266574e-3f, 9.618437357674640e-3f, 5.550332471162809e-2f, 2.402264791363012e-1f,
                          6.931472028550421e-1f, 1.f})
      y = _mm512_fmadd_ps(y, f, _mm512_set1_ps(c));
    return _mm512_scalef_ps(y, n);
  }
  // The softmax's P and scale * dS straight into the pair buffer ws by vcvtne2ps2bf16 (bf16_from_float's
  // bits but for denormals, which become zero: bf16_pairs_ne2, bf16_avx512.h): the forward's P as pairs
  // along keys, (BLK, BLK / 2), 32 keys e.. of a row at a time; the backward's P and dS of rows r, r + 1
  // as pairs across queries, (BLK / 2, BLK) each, then dS along keys (BLK, BLK / 2).
  static constexpr int64_t kHalf = int64_t(BLK) * BLK / 2;  // items of one pair matrix
  template <class Vec>
  static void put_p(float*, void* ws, int64_t e, const Vec* pv) {
    const __m512i h = reinterpret_cast<__m512i>(_mm512_cvtne2ps_pbh(pv[1], pv[0]));  // 32 keys in order
    _mm512_storeu_si512(static_cast<uint16_t*>(ws) + e, h);
  }
  template <class Vec>
  static void put_grad_operands(float*, float*, void* ws, int r, int j, const Vec* pv, const Vec* dsv) {
    uint32_t* buf = static_cast<uint32_t*>(ws);
    _mm512_storeu_si512(buf + r / 2 * BLK + j, bf16_pairs_ne2(pv[0], pv[1]));
    _mm512_storeu_si512(buf + kHalf + r / 2 * BLK + j, bf16_pairs_ne2(dsv[0], dsv[1]));
    const __m512i rows = reinterpret_cast<__m512i>(_mm512_cvtne2ps_pbh(dsv[1], dsv[0]));  // row r's 16, r + 1's
    uint16_t* along = reinterpret_cast<uint16_t*>(buf + 2 * kHalf) + r * BLK + j;
    _mm256_storeu_si256(reinterpret_cast<__m256i*>(along), _mm512_castsi512_si256(rows));
    _mm256_storeu_si256(reinterpret_cast<__m256i*>(along + BLK), _mm512_extracti64x4_epi64(rows, 1));
  }

  static void scores(const AttnPlan& p, int b, int64_t i0, int64_t j0, float* s, void*) {
    mm(BLK, p.Dpad / 2, block(p, p.qp, b, i0), 1, BLK, block(p, p.kp, b, j0), BLK, s, BLK, false);
  }
  static void dp(const AttnPlan& p, int b, int64_t i0, int64_t j0, float* dp, void*) {
    mm(BLK, p.Dpad / 2, block(p, p.gop, b, i0), 1, BLK, block(p, p.vp, b, j0), BLK, dp, BLK, false);
  }
  static void pv(const AttnPlan& p, int b, int64_t j0, const float*, float* o, void* ws) {
    const uint32_t* pp = static_cast<const uint32_t*>(ws);
    mm(p.Dpad, BLK / 2, pp, BLK / 2, 1, tokens(p, p.vtp, b, j0), p.Dpad, o, p.Dpad, true);
  }
  static void grads(const AttnPlan& p, int b, int64_t i0, int64_t j0, const float*, const float*, float* dqt,
                    void* ws, bool kv_first, bool q_first) {
    const int64_t D = p.Dpad, row0 = (b * p.Tpad + i0) * D, key0 = (b * p.Tpad + j0) * D;
    const uint32_t* buf = static_cast<const uint32_t*>(ws);
    mm(D, BLK / 2, buf, 1, BLK, tokens(p, p.gotp, b, i0), D, p.dvt + key0, D, !kv_first);
    mm(D, BLK / 2, buf + kHalf, 1, BLK, tokens(p, p.qtp, b, i0), D, p.dkt + key0, D, !kv_first);
    mm(D, BLK / 2, buf + 2 * kHalf, BLK / 2, 1, tokens(p, p.ktp, b, j0), D, dqt + row0, D, !q_first);
  }
};

}  // namespace genudc::attention_detail
