// The Winograd weight transform (winograd_weights_simd.h) for AVX-512 (this TU is built with the
// AVX-512 flags), fp32; the bf16 pairs: winograd_weights_avx512bf16.cpp.
// No FP contraction here: G's products by 1/2 feed the next axis's sums, and fused into them they
// would round differently where a product is a denormal (the old scalar transform never fused them).
#pragma GCC optimize("fp-contract=off")
#include "winograd_weights_simd.h"

namespace genudc::winograd_detail {
void winograd_weights_avx512(const WeightsJob& j, float* u) { WinogradWeights<xsimd::avx512bw>::run_fp32(j, u); }
}  // namespace genudc::winograd_detail
