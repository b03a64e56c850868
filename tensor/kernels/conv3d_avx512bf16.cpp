// conv3d SIMD drivers on bf16 pairs (vdpbf16ps), for CPUs with AVX512-BF16: this TU is built with
// the AVX-512 flags plus -mavx512bf16 and runs only where has_avx512_bf16() (bf16.h). Its own
// symbols are Conv3dSimd<avx512bw, Bf16Pair>'s and Conv3dWgradSimd's; the inline xsimd helpers it shares with the AVX-512
// TUs are plain fp32 code, for which GCC emits no AVX512-BF16 instruction, so whichever copy the
// linker keeps runs on any AVX-512 CPU.
#include "conv3d_bf16_simd.h"
#include "conv3d_wgrad_simd.h"

namespace genudc::conv3d_detail {

void conv3d_gather_avx512bf16(const GatherPlanT<Bf16Pair>& p) { Conv3dSimd<xsimd::avx512bw, Bf16Pair>::gather(p); }
void conv3d_wgrad_avx512bf16(const WgradPlanT<Bf16Pair>& p) { Conv3dWgradSimd<xsimd::avx512bw, Bf16Pair>::wgrad(p); }

}  // namespace genudc::conv3d_detail
