// conv3d SIMD drivers instantiated for AVX2 + FMA (the portable baseline flags).
#include "conv3d_simd.h"
#include "conv3d_wgrad_simd.h"

namespace genudc::conv3d_detail {

void conv3d_gather_avx2(const GatherPlan& p) { Conv3dSimd<xsimd::fma3<xsimd::avx2>>::gather(p); }
void conv3d_wgrad_avx2(const WgradPlan& p) { Conv3dWgradSimd<xsimd::fma3<xsimd::avx2>>::wgrad(p); }

}  // namespace genudc::conv3d_detail
