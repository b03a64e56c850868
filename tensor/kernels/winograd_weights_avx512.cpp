// The Winograd weight transforms (winograd_weights_simd.h) for AVX-512 (this TU is built with the
// AVX-512 flags): fp32, and the bf16 pairs rounded by bf16_round16 (bf16.h's bits).
// No FP contraction here: G's products by 1/2 feed the next axis's sums, and fused into them they
// would round differently where a product is a denormal (the old scalar transform never fused them).
#pragma GCC optimize("fp-contract=off")
#include "bf16_avx512.h"
#include "winograd_weights_simd.h"

namespace genudc::winograd_detail {

using Weights512 = WinogradWeights<xsimd::avx512bw>;

void winograd_weights_avx512(const WeightsJob& j, float* u) {
  Weights512::run<1>(j, [&](int i, int o0, int pos, const Weights512::B (*t)[kPositions]) {
    Weights512::store(u + pos * j.pos_stride + int64_t(i) * j.CoutP + o0, t[0][pos], j.stream);
  });
}

void winograd_weight_pairs_avx512(const WeightsJob& j, conv3d_detail::Bf16Pair* u2) {
  Weights512::run<2>(j, [&](int ip, int o0, int pos, const Weights512::B (*t)[kPositions]) {
    const __m512i lo = bf16_round16(_mm512_castps_si512(t[0][pos]));
    const __m512i hi = _mm512_slli_epi32(bf16_round16(_mm512_castps_si512(t[1][pos])), 16);
    float* at = reinterpret_cast<float*>(u2 + pos * j.pos_stride + int64_t(ip) * j.CoutP + o0);
    Weights512::store(at, Weights512::B(_mm512_castsi512_ps(_mm512_or_si512(lo, hi))), j.stream);
  });
}

}  // namespace genudc::winograd_detail
