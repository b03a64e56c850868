// The pointwise conv3d kernels (conv3d_pointwise_simd.h) instantiated for AVX2 + FMA (the portable baseline flags).
#include "conv3d_pointwise_simd.h"

namespace genudc::conv3d_detail {

using Avx2 = xsimd::fma3<xsimd::avx2>;
void conv3d_pointwise_avx2(const PointwisePlan& p) { PointwiseSimd<Avx2>::run(p); }
void conv3d_pointwise_wgrad_avx2(const PointwiseWgradPlan& p, float* gw) { PointwiseSimd<Avx2>::wgrad(p, gw); }
void conv3d_pointwise_bwd_avx2(const PointwiseWgradPlan& p, const PointwisePlan& dp, float* gw) {
  PointwiseSimd<Avx2>::wgrad_and_data(p, dp, gw);
}

}  // namespace genudc::conv3d_detail
