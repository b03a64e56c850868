// Fused attention SIMD drivers instantiated for AVX-512 (this TU is built with the AVX-512 flags).
#include "attention_simd.h"

namespace genudc::attention_detail {
void attention_fwd_avx512(const AttnPlan& p) { AttentionSimd<xsimd::avx512bw>::fwd(p); }
void attention_bwd_avx512(const AttnPlan& p) { AttentionSimd<xsimd::avx512bw>::bwd(p); }
}  // namespace genudc::attention_detail
