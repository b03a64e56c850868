// Fused attention SIMD drivers instantiated for AVX-512 (this TU is built with the AVX-512 flags).
#include "attention_simd.h"

namespace genudc::attention_detail {
using A = xsimd::avx512bw;
void attention_fwd_avx512(const AttnPlan& p) {
  if (p.blk == kAttnSmallBlock) return AttentionSimd<A, Fp32Products<A, kAttnSmallBlock>>::fwd(p);
  AttentionSimd<A>::fwd(p);
}
void attention_bwd_avx512(const AttnPlan& p) {
  if (p.blk == kAttnSmallBlock) return AttentionSimd<A, Fp32Products<A, kAttnSmallBlock>>::bwd(p);
  AttentionSimd<A>::bwd(p);
}
}  // namespace genudc::attention_detail
