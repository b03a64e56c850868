// The pointwise conv3d kernels (conv3d_pointwise_simd.h) instantiated for AVX-512 (this TU is built with the AVX-512 flags).
#include "conv3d_pointwise_simd.h"

namespace genudc::conv3d_detail {

void conv3d_pointwise_avx512(const PointwisePlan& p) { PointwiseSimd<xsimd::avx512bw>::run(p); }
void conv3d_pointwise_wgrad_avx512(const PointwiseWgradPlan& p, float* gw) { PointwiseSimd<xsimd::avx512bw>::wgrad(p, gw); }
void conv3d_pointwise_bwd_avx512(const PointwiseWgradPlan& p, const PointwisePlan& dp, float* gw) {
  PointwiseSimd<xsimd::avx512bw>::wgrad_and_data(p, dp, gw);
}

}  // namespace genudc::conv3d_detail
