// Winograd F(2x2x2, 3x3x3) driver (winograd_simd.h) on bf16 pairs, for CPUs with AVX512-BF16: this TU
// is built with the AVX-512 flags plus -mavx512bf16 and runs only where has_avx512_bf16() (bf16.h).
// The transforms stay fp32; V's 16 channels of a position are rounded into 8 pairs by vcvtneps2bf16:
// bf16_from_float's rounding (nearest, ties to even, NaN quiet with its sign) except that it flushes
// fp32 denormals to zero. vdpbf16ps reads bf16 denormals as zero anyway, so the products differ only
// where V lies in [2^-126 - 2^-134, 2^-126) (rounded up to the smallest normal bf16 by bf16.h), by
// 2^-126. bf16.h's integer form here measured 1.04-1.09x the kernel time (128 -> 128 16^3 N = 4,
// 64 -> 64 32^3). U is rounded by bf16_pairs (winograd_fwd.cpp). Each GEMM step is one vdpbf16ps:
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
    _mm256_store_si256(reinterpret_cast<__m256i*>(v), reinterpret_cast<__m256i>(_mm512_cvtneps_pbh(a)));
  }
  static V load(const Bf16Pair* p) { return reinterpret_cast<V>(_mm512_load_si512(p)); }
  static V bcast(const Bf16Pair* p) { return reinterpret_cast<V>(_mm512_set1_epi32(int(*p))); }
  static B madd(V a, V b, B acc) { return B(_mm512_dpbf16_ps(acc, a, b)); }
};

void winograd_avx512bf16(const WinogradPlanT<Bf16Pair>& p) { WinogradSimd<xsimd::avx512bw, Bf16Pair>::run(p); }

}  // namespace genudc::winograd_detail
