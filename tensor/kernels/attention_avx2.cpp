// Fused attention SIMD drivers instantiated for AVX2 + FMA.
#include "attention_simd.h"

namespace genudc::attention_detail {
using A = xsimd::fma3<xsimd::avx2>;
void attention_fwd_avx2(const AttnPlan& p) {
  if (p.blk == kAttnSmallBlock) return AttentionSimd<A, Fp32Products<A, kAttnSmallBlock>>::fwd(p);
  AttentionSimd<A>::fwd(p);
}
void attention_bwd_avx2(const AttnPlan& p) {
  if (p.blk == kAttnSmallBlock) return AttentionSimd<A, Fp32Products<A, kAttnSmallBlock>>::bwd(p);
  AttentionSimd<A>::bwd(p);
}
}  // namespace genudc::attention_detail
