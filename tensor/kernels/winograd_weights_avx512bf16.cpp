// The Winograd weight transform (winograd_weights_simd.h) rounded to bf16 pairs, for CPUs with
// AVX512-BF16 (this TU is built with the AVX-512 flags plus -mavx512bf16; run only where
// has_avx512_bf16()). No FP contraction: see winograd_weights_avx512.cpp.
#pragma GCC optimize("fp-contract=off")
#include "bf16_avx512.h"
#include "winograd_weights_simd.h"

namespace genudc::winograd_detail {

namespace {

using Weights512 = WinogradWeights<xsimd::avx512bw>;
using B512 = Weights512::B;

// The pairs (lo[o], hi[o]) rounded as bf16_pair: bf16_pairs_ne2 (vcvtne2ps2bf16, two vectors in one
// instruction, then interleaved by vpermw) rounds as bf16.h (nearest even, NaN quiet with its sign) but flushes
// denormal inputs to zero; a vector holding one takes bf16_round16, bf16.h's integer form. The integer
// form alone took 40 % of the bf16 transform's samples (perf, 32 -> 32, warm caches).
__m512 round_pairs(__m512 lo, __m512 hi) {
  if (_mm512_fpclass_ps_mask(lo, 0x20) | _mm512_fpclass_ps_mask(hi, 0x20)) {  // 0x20: denormal
    const __m512i l = bf16_round16(_mm512_castps_si512(lo));
    return _mm512_castsi512_ps(_mm512_or_si512(l, _mm512_slli_epi32(bf16_round16(_mm512_castps_si512(hi)), 16)));
  }
  return _mm512_castsi512_ps(bf16_pairs_ne2(lo, hi));
}

}  // namespace

void winograd_weight_pairs_avx512bf16(const WeightsJob& j, conv3d_detail::Bf16Pair* u2) {
  const auto finish = [](const B512* t) { return B512(round_pairs(t[0], t[1])); };
  float* dst = reinterpret_cast<float*>(u2);  // 4-byte items
  if (j.stream)
    Weights512::run<2, true>(j, finish, dst);
  else
    Weights512::run<2, false>(j, finish, dst);
}

}  // namespace genudc::winograd_detail
