// Winograd F(2x2x2, 3x3x3) driver instantiated for AVX2 + FMA (the portable baseline flags).
#include "winograd_simd.h"

namespace genudc::winograd_detail {
void winograd_avx2(const WinogradPlan& p) { WinogradSimd<xsimd::fma3<xsimd::avx2>>::run(p); }
}  // namespace genudc::winograd_detail
