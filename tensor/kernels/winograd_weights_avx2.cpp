// The Winograd weight transform (winograd_weights_simd.h) for AVX2 + FMA (the portable baseline flags).
// No FP contraction here: see winograd_weights_avx512.cpp.
#pragma GCC optimize("fp-contract=off")
#include "winograd_weights_simd.h"

namespace genudc::winograd_detail {
void winograd_weights_avx2(const WeightsJob& j, float* u) { WinogradWeights<xsimd::fma3<xsimd::avx2>>::run_fp32(j, u); }
}  // namespace genudc::winograd_detail
