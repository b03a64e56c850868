// GEMM SIMD driver instantiated for AVX2 + FMA.
#include "gemm_simd.h"

namespace genudc::gemm_detail {
void gemm_avx2(const GemmPlan& p) { GemmSimd<xsimd::fma3<xsimd::avx2>>::run(p); }
}  // namespace genudc::gemm_detail
