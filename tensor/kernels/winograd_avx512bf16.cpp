// Winograd F(2x2x2, 3x3x3) driver (winograd_simd.h) on bf16 pairs, for CPUs with AVX512-BF16: this TU
// is built with the AVX-512 flags plus -mavx512bf16 and runs only where has_avx512_bf16() (bf16.h).
// The transforms stay fp32; V's 16 channels of a position are rounded (bf16_from_float's integer form,
// round to nearest even: the same bits as bf16.h) into 8 pairs, and each GEMM step is one vdpbf16ps:
// acc[o] += v.lo * u[o].lo + v.hi * u[o].hi (two input channels x 16 outputs, fp32 sums). The inline
// xsimd helpers shared with the AVX-512 TU are plain fp32 code (see conv3d_avx512bf16.cpp).
#include <immintrin.h>

#include "winograd_simd.h"

namespace genudc::winograd_detail {

using conv3d_detail::Bf16Pair;

template <>
struct WinogradOps<xsimd::avx512bw, Bf16Pair> {
  using B = xsimd::batch<float, xsimd::avx512bw>;
  using V = __m512bh;  // 16 bf16 pairs
  // 16 fp32 (channels c .. c + 15) -> 16 bf16 in order = pairs (c, c + 1), ..., 32 bytes at v.
  static void store_v(B a, Bf16Pair* v) {
    const __m512i u = _mm512_castps_si512(a);
    const __m512i hi = _mm512_srli_epi32(u, 16);
    const __m512i lsb = _mm512_and_si512(hi, _mm512_set1_epi32(1));
    const __m512i rounded = _mm512_srli_epi32(_mm512_add_epi32(_mm512_add_epi32(u, _mm512_set1_epi32(0x7fff)), lsb), 16);
    const __mmask16 nan = _mm512_cmpgt_epu32_mask(_mm512_and_si512(u, _mm512_set1_epi32(0x7fffffff)), _mm512_set1_epi32(0x7f800000));
    const __m512i r = _mm512_mask_blend_epi32(nan, rounded, _mm512_or_si512(hi, _mm512_set1_epi32(0x40)));
    _mm256_store_si256(reinterpret_cast<__m256i*>(v), _mm512_cvtepi32_epi16(r));
  }
  static V load(const Bf16Pair* p) { return reinterpret_cast<V>(_mm512_load_si512(p)); }
  static V bcast(const Bf16Pair* p) { return reinterpret_cast<V>(_mm512_set1_epi32(int(*p))); }
  static B madd(V a, V b, B acc) { return B(_mm512_dpbf16_ps(acc, a, b)); }
};

void winograd_avx512bf16(const WinogradPlanT<Bf16Pair>& p) { WinogradSimd<xsimd::avx512bw, Bf16Pair>::run(p); }

}  // namespace genudc::winograd_detail
