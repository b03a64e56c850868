// The pointwise conv3d kernels (conv3d_pointwise_simd.h) instantiated for AVX2 + FMA (the portable baseline flags).
#include "conv3d_pointwise_simd.h"

namespace genudc::conv3d_detail {

using Avx2 = xsimd::fma3<xsimd::avx2>;
void conv3d_pointwise_avx2(const PointwisePlan& p) { PointwiseSimd<Avx2>::run(p); }
void conv3d_pointwise_wgrad_avx2(const PointwiseWgradPlan& p, float* gw) { PointwiseSimd<Avx2>::wgrad(p, gw); }

}  // namespace genudc::conv3d_detail
