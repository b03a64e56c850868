// Fused attention on bf16 pairs (vdpbf16ps), for CPUs with AVX512-BF16: this TU is built with the
// AVX-512 flags plus -mavx512bf16 and runs only where has_avx512_bf16() (bf16.h). Its own symbols are
// AttentionSimd<avx512bw, Bf16Products<BLK>>'s; the inline helpers it shares with the AVX-512 TU are fp32
// code, for which GCC emits no AVX512-BF16 instruction (as in conv3d_avx512bf16.cpp).
#include "attention_bf16_simd.h"

namespace genudc::attention_detail {
using A = xsimd::avx512bw;
void attention_fwd_avx512bf16(const AttnPlan& p) {
  if (p.blk == kAttnSmallBlock) return AttentionSimd<A, Bf16Products<kAttnSmallBlock>>::fwd(p);
  AttentionSimd<A, Bf16Products<>>::fwd(p);
}
void attention_bwd_avx512bf16(const AttnPlan& p) {
  if (p.blk == kAttnSmallBlock) return AttentionSimd<A, Bf16Products<kAttnSmallBlock>>::bwd(p);
  AttentionSimd<A, Bf16Products<>>::bwd(p);
}
}  // namespace genudc::attention_detail
