// Dispatched kernel entry points: an ordered list of fast kernels, each accepting or refusing the
// shape, ending in the float reference. (So far only the references are in the list.)
#include "attention.h"
#include "conv3d.h"
#include "gemm.h"
#include "group_norm.h"

namespace genudc {

void conv3d_fwd(const Conv3dShape& s, const float* x, const float* w, const float* b, float* y) {
  conv3d_fwd_ref<float>(s, x, w, b, y);
}
void conv3d_bwd_data(const Conv3dShape& s, const float* gy, const float* w, float* gx) {
  conv3d_bwd_data_ref<float>(s, gy, w, gx);
}
void conv3d_bwd_weights(const Conv3dShape& s, const float* x, const float* gy, float* gw, float* gb) {
  conv3d_bwd_weights_ref<float>(s, x, gy, gw, gb);
}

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
