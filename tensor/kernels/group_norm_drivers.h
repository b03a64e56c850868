// Internal to the GroupNorm kernels: declarations of the per-ISA SIMD drivers (group_norm_simd.h),
// defined in group_norm_avx512.cpp / group_norm_avx2.cpp and called by group_norm_fast.cpp.
#pragma once
#include "group_norm.h"

namespace genudc::group_norm_detail {

// bwd writes per-(n, c) partial sums to part (N, C, 2): sum gz, sum gz * xhat; gx += (may be null; = with
// overwrite_gx).
void group_norm_fwd_avx512(const GroupNormShape& s, const float* x, const float* gamma, const float* beta, float* y,
                           float* mean, float* rstd);
void group_norm_apply_avx512(const GroupNormShape& s, const float* x, const float* gamma, const float* beta,
                             const float* mean, const float* rstd, float* y);
void group_norm_bwd_avx512(const GroupNormShape& s, const float* x, const float* gamma, const float* beta,
                           const float* mean, const float* rstd, const float* gy, float* gx, float* part,
                           bool overwrite_gx, float* y);
void group_norm_fwd_avx2(const GroupNormShape& s, const float* x, const float* gamma, const float* beta, float* y,
                         float* mean, float* rstd);
void group_norm_apply_avx2(const GroupNormShape& s, const float* x, const float* gamma, const float* beta,
                           const float* mean, const float* rstd, float* y);
void group_norm_bwd_avx2(const GroupNormShape& s, const float* x, const float* gamma, const float* beta,
                         const float* mean, const float* rstd, const float* gy, float* gx, float* part,
                         bool overwrite_gx, float* y);

}  // namespace genudc::group_norm_detail
