// Winograd F(2x2x2, 3x3x3) driver instantiated for AVX-512 (this TU is built with the AVX-512 flags).
#include "winograd_simd.h"

namespace genudc::winograd_detail {
void winograd_avx512(const WinogradPlan& p) { WinogradSimd<xsimd::avx512bw>::run(p); }
}  // namespace genudc::winograd_detail
