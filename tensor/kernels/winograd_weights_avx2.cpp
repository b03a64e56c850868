// The Winograd weight transform (winograd_weights_simd.h) for AVX2 + FMA (the portable baseline flags).
// No FP contraction here: see winograd_weights_avx512.cpp.
#pragma GCC optimize("fp-contract=off")
#include "winograd_weights_simd.h"

namespace genudc::winograd_detail {

void winograd_weights_avx2(const WeightsJob& j, float* u) {
  using Weights = WinogradWeights<xsimd::fma3<xsimd::avx2>>;
  Weights::run<1>(j, [&](int i, int o0, int pos, const Weights::B (*t)[kPositions]) {
    Weights::store(u + pos * j.pos_stride + int64_t(i) * j.CoutP + o0, t[0][pos], j.stream);
  });
}

}  // namespace genudc::winograd_detail
