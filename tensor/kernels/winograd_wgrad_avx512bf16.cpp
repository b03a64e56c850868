// Winograd F(2x2x2, 3x3x3) backward-weights, the bf16 part (winograd_wgrad.h), for CPUs with
// AVX512-BF16: the driver of winograd_wgrad_simd.h on bf16 pairs along the tiles. The transforms stay
// fp32 and are rounded as they are stored, tile 2k in the low and tile 2k + 1 in the high half of item
// k; one vdpbf16ps = 2 tiles x 16 channel pairs, fp32 accumulation. The rounding is vcvtneps2bf16's, as
// in the bf16 Winograd forward (winograd_avx512bf16.cpp): bf16_from_float's (nearest, ties to even, NaN
// quiet) except that fp32 denormals flush to zero, and vdpbf16ps reads bf16 denormals as zero anyway,
// so only transforms in [2^-126 - 2^-134, 2^-126) (rounded up to the smallest normal by bf16.h) differ.
// bf16.h's integer form in its place: see docs/kernels.md "Session 12: Winograd backward-weights
// without the x repack". This TU is built with the AVX-512 flags plus -mavx512bf16 and runs only where
// has_avx512_bf16(); the inline fp32 helpers it shares with the AVX-512 TUs hold no AVX512-BF16
// instruction (see conv3d_avx512bf16.cpp).
#include "bf16_avx512.h"
#include "conv3d_plan.h"
#include "winograd_wgrad_simd.h"

namespace genudc::conv3d_detail {

namespace {

struct Bf16Ops {
  using Item = Bf16Pair;
  using V = __m512bh;  // 16 bf16 pairs
  static constexpr int kTiles = 2;
  // v rounded, stored as half `half` of the 16 pairs at dst (16-bit masked stores: the other half is
  // kept; maskz: GCC 12's plain forms warn of their undefined pass-through).
  static void put(Bf16Pair* dst, __m512 v, int half) {
    const __m256i b = reinterpret_cast<__m256i>(_mm512_cvtneps_pbh(v));
    const __m512i r = _mm512_maskz_cvtepu16_epi32(__mmask16(0xffff), b);  // bf16 in the low halves
    if (half == 0)
      _mm512_mask_storeu_epi16(dst, 0x55555555u, r);
    else
      _mm512_mask_storeu_epi16(dst, 0xAAAAAAAAu, _mm512_maskz_slli_epi32(__mmask16(0xffff), r, 16));
  }
  // The pairs (v0[c], v1[c]) of 16 channels rounded, at dst: vcvtne2ps2bf16 (the rounding of put's
  // vcvtneps2bf16: the same bits), then the two halves interleaved (bf16_pairs_ne2).
  static void put_pair(Bf16Pair* dst, __m512 v0, __m512 v1) {
    _mm512_storeu_si512(dst, bf16_pairs_ne2(v0, v1));
  }
  // 16 tiles rounded, in order: 8 pairs (tile 2k low, 2k + 1 high).
  static void put_tiles(Bf16Pair* dst, __m512 v) {
    _mm256_storeu_si256(reinterpret_cast<__m256i*>(dst), reinterpret_cast<__m256i>(_mm512_cvtneps_pbh(v)));
  }
  // 32 tiles rounded, in order (v0 the first 16): 16 pairs; vcvtne2ps2bf16 puts its second operand low.
  static void put_tiles2(Bf16Pair* dst, __m512 v0, __m512 v1) {
    _mm512_storeu_si512(dst, reinterpret_cast<__m512i>(_mm512_cvtne2ps_pbh(v1, v0)));
  }
  static V load(const Bf16Pair* p) { return reinterpret_cast<V>(_mm512_loadu_si512(p)); }
  static V bcast(const Bf16Pair* p) { return reinterpret_cast<V>(_mm512_set1_epi32(int(*p))); }
  static __m512 madd(V g, V x, __m512 acc) { return _mm512_dpbf16_ps(acc, g, x); }
};

}  // namespace

void winograd_wgrad_dw_avx512bf16(const WinoWgradPlan& p) { WinoWgradSimd<Bf16Ops>::fill(p); }

}  // namespace genudc::conv3d_detail
