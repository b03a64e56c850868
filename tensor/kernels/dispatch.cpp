// Dispatched entry points of the kernels that have no fast path yet: they call the float reference.
// (conv3d dispatches in conv3d_fast.cpp.)
#include "attention.h"
#include "gemm.h"
#include "group_norm.h"

namespace genudc {

void gemm(bool trans_a, bool trans_b, int64_t M, int64_t N, int64_t K, float alpha, const float* A, int64_t lda,
          const float* B, int64_t ldb, float beta, float* C, int64_t ldc) {
  gemm_ref<float>(trans_a, trans_b, M, N, K, alpha, A, lda, B, ldb, beta, C, ldc);
}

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
