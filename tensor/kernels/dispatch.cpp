// Dispatched entry points of the kernels that have no fast path yet: they call the float reference.
// (conv3d and gemm dispatch in conv3d_fast.cpp and gemm_fast.cpp.)
#include "attention.h"
#include "group_norm.h"

namespace genudc {

void attention_fwd(const AttentionShape& s, const float* q, const float* k, const float* v, float* o, float* lse) {
  attention_fwd_ref<float>(s, q, k, v, o, lse);
}
void attention_bwd(const AttentionShape& s, const float* q, const float* k, const float* v, const float* o,
                   const float* lse, const float* go, float* gq, float* gk, float* gv) {
  attention_bwd_ref<float>(s, q, k, v, o, lse, go, gq, gk, gv);
}

void group_norm_fwd(const GroupNormShape& s, const float* x, const float* gamma, const float* beta, float* y,
                    float* mean, float* rstd) {
  group_norm_fwd_ref<float>(s, x, gamma, beta, y, mean, rstd);
}
void group_norm_bwd(const GroupNormShape& s, const float* x, const float* gamma, const float* beta,
                    const float* mean, const float* rstd, const float* gy, float* gx, float* ggamma, float* gbeta) {
  group_norm_bwd_ref<float>(s, x, gamma, beta, mean, rstd, gy, gx, ggamma, gbeta);
}

}  // namespace genudc
