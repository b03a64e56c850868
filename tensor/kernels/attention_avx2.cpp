// Fused attention SIMD drivers instantiated for AVX2 + FMA.
#include "attention_simd.h"

namespace genudc::attention_detail {
void attention_fwd_avx2(const AttnPlan& p) { AttentionSimd<xsimd::fma3<xsimd::avx2>>::fwd(p); }
void attention_bwd_avx2(const AttnPlan& p) { AttentionSimd<xsimd::fma3<xsimd::avx2>>::bwd(p); }
}  // namespace genudc::attention_detail
