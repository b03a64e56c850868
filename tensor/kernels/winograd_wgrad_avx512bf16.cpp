// Winograd F(2x2x2, 3x3x3) backward-weights, the bf16 part (winograd_wgrad.h), for CPUs with
// AVX512-BF16: the driver of winograd_wgrad_simd.h on bf16 pairs along the tiles. The transforms stay
// fp32 and are rounded (bf16_from_float's round to nearest even) as they are stored, tile 2k in the
// low and tile 2k + 1 in the high half of item k; one vdpbf16ps = 2 tiles x 16 channel pairs, fp32
// accumulation. This TU is built with the AVX-512 flags plus -mavx512bf16 and runs only where
// has_avx512_bf16(); the inline fp32 helpers it shares with the AVX-512 TUs hold no AVX512-BF16
// instruction (see conv3d_avx512bf16.cpp).
#include "conv3d_plan.h"
#include "winograd_wgrad_simd.h"

namespace genudc::conv3d_detail {

namespace {

// v >> 16 per 32-bit lane (maskz: GCC 12's _mm512_srli_epi32 warns of its undefined pass-through).
inline __m512i shift_right16(__m512i v) { return _mm512_maskz_srli_epi32(__mmask16(0xffff), v, 16); }

struct Bf16Ops {
  using Item = Bf16Pair;
  using V = __m512bh;  // 16 bf16 pairs
  static constexpr int kTiles = 2;
  // bf16_from_float's integer form (round to nearest even, NaN quiet) of v, in the upper half of each lane.
  static __m512i round(__m512 v) {
    const __m512i u = _mm512_castps_si512(v);
    const __m512i lsb = _mm512_and_si512(shift_right16(u), _mm512_set1_epi32(1));
    const __m512i r = _mm512_add_epi32(u, _mm512_add_epi32(lsb, _mm512_set1_epi32(0x7fff)));
    const __mmask16 nan = _mm512_cmpgt_epi32_mask(_mm512_and_si512(u, _mm512_set1_epi32(0x7fffffff)),
                                                  _mm512_set1_epi32(0x7f800000));
    return _mm512_mask_or_epi32(r, nan, u, _mm512_set1_epi32(0x400000));
  }
  // v rounded, stored as half `half` of the 16 pairs at dst (16-bit masked stores: the other half is kept).
  static void put(Bf16Pair* dst, __m512 v, int half) {
    const __m512i r = round(v);
    if (half == 0)
      _mm512_mask_storeu_epi16(dst, 0x55555555u, shift_right16(r));
    else
      _mm512_mask_storeu_epi16(dst, 0xAAAAAAAAu, r);
  }
  // 16 tiles rounded, in order: 8 pairs (tile 2k low, 2k + 1 high).
  static void put_tiles(Bf16Pair* dst, __m512 v) {
    const __m256i b = _mm512_maskz_cvtepi32_epi16(__mmask16(0xffff), shift_right16(round(v)));  // maskz: as above
    _mm256_storeu_si256(reinterpret_cast<__m256i*>(dst), b);
  }
  static V load(const Bf16Pair* p) { return reinterpret_cast<V>(_mm512_loadu_si512(p)); }
  static V bcast(const Bf16Pair* p) { return reinterpret_cast<V>(_mm512_set1_epi32(int(*p))); }
  static __m512 madd(V g, V x, __m512 acc) { return _mm512_dpbf16_ps(acc, g, x); }
};

}  // namespace

void winograd_wgrad_dw_avx512bf16(const WinoWgradPlan& p) { WinoWgradSimd<Bf16Ops>::fill(p); }

}  // namespace genudc::conv3d_detail
