// GroupNorm SIMD drivers instantiated for AVX2 + FMA.
#include "group_norm_drivers.h"
#include "group_norm_simd.h"

namespace genudc::group_norm_detail {
void group_norm_fwd_avx2(const GroupNormShape& s, const float* x, const float* gamma, const float* beta, float* y,
                           float* mean, float* rstd) {
  GroupNormSimd<xsimd::fma3<xsimd::avx2>>::fwd(s, x, gamma, beta, y, mean, rstd);
}
void group_norm_apply_avx2(const GroupNormShape& s, const float* x, const float* gamma, const float* beta,
                         const float* mean, const float* rstd, float* y) {
  GroupNormSimd<xsimd::fma3<xsimd::avx2>>::apply(s, x, gamma, beta, mean, rstd, y);
}
void group_norm_bwd_avx2(const GroupNormShape& s, const float* x, const float* gamma, const float* beta,
                           const float* mean, const float* rstd, const float* gy, float* gx, float* part,
                           bool overwrite_gx, float* y) {
  GroupNormSimd<xsimd::fma3<xsimd::avx2>>::bwd(s, x, gamma, beta, mean, rstd, gy, gx, part, overwrite_gx, y);
}
}  // namespace genudc::group_norm_detail
