// Dispatched entry points of the kernels that have no fast path yet: they call the float reference.
// (conv3d, gemm and group_norm dispatch in their *_fast.cpp.)
#include "attention.h"

namespace genudc {

void attention_fwd(const AttentionShape& s, const float* q, const float* k, const float* v, float* o, float* lse) {
  attention_fwd_ref<float>(s, q, k, v, o, lse);
}
void attention_bwd(const AttentionShape& s, const float* q, const float* k, const float* v, const float* o,
                   const float* lse, const float* go, float* gq, float* gk, float* gv) {
  attention_bwd_ref<float>(s, q, k, v, o, lse, go, gq, gk, gv);
}

}  // namespace genudc
