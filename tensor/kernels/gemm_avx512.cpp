// GEMM SIMD driver instantiated for AVX-512 (this TU is built with the AVX-512 flags).
#include "gemm_simd.h"

namespace genudc::gemm_detail {
void gemm_avx512(const GemmPlan& p) { GemmSimd<xsimd::avx512bw>::run(p); }
}  // namespace genudc::gemm_detail
