// conv3d SIMD drivers (and the small-output backward-weights) instantiated for AVX-512 (this TU is built with the AVX-512 flags).
#include "conv3d_simd.h"
#include "conv3d_wgrad_simd.h"
#include "conv3d_small_out_simd.h"

namespace genudc::conv3d_detail {

void conv3d_gather_avx512(const GatherPlan& p) { Conv3dSimd<xsimd::avx512bw>::gather(p); }
void conv3d_wgrad_avx512(const WgradPlan& p) { Conv3dWgradSimd<xsimd::avx512bw>::wgrad(p); }
void conv3d_small_out_wgrad_avx512(const SmallOutWgradPlan& p) {
  Conv3dSmallOutSimd<xsimd::avx512bw>::small_out_wgrad(p);
}

}  // namespace genudc::conv3d_detail
