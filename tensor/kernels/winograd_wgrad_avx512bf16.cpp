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
  // 16 tiles rounded, in order: 8 pairs (tile 2k low, 2k + 1 high).
  static void put_tiles(Bf16Pair* dst, __m512 v) {
    const __m256i b = _mm512_maskz_cvtepi32_epi16(__mmask16(0xffff), shift_right16(round(v)));  // maskz: as above
    _mm256_storeu_si256(reinterpret_cast<__m256i*>(dst), b);
  }
  // The stage of one position: channel j's 8 pairs at slot(j), channels j and j + 8 in one 64-byte row.
  static constexpr int kStageQ = 16 * 8;
  static int slot(int j) { return (j % 8 * 2 + j / 8) * 8; }
  // d[k * ld + j] = pair k of channel j for k < 8, j < 16: an 8 x 8 transpose in each 256-bit half of
  // the stage's rows (unpacks and shuffles within the 128-bit lanes, then a lane permute).
  static void transpose_rows(const Bf16Pair* s, Bf16Pair* d, int64_t ld) {
    const __m512i lanes0 = _mm512_set_epi32(27, 26, 25, 24, 11, 10, 9, 8, 19, 18, 17, 16, 3, 2, 1, 0);
    const __m512i lanes1 = _mm512_add_epi32(lanes0, _mm512_set1_epi32(4));
    const float* f = reinterpret_cast<const float*>(s);
    const __mmask16 all = 0xffff;  // maskz forms: GCC 12 warns of the plain ones' undefined pass-through
    __m512 t[8], u[8];
    for (int i = 0; i < 8; i += 2) {
      const __m512 r0 = _mm512_load_ps(f + i * 16), r1 = _mm512_load_ps(f + i * 16 + 16);
      t[i] = _mm512_maskz_unpacklo_ps(all, r0, r1), t[i + 1] = _mm512_maskz_unpackhi_ps(all, r0, r1);
    }
    for (int i = 0; i < 8; i += 4) {  // u[i + k], 128-bit lane l: pair 4 (l % 2) + k of rows i .. i + 3
      u[i] = _mm512_maskz_shuffle_ps(all, t[i], t[i + 2], 0x44), u[i + 1] = _mm512_maskz_shuffle_ps(all, t[i], t[i + 2], 0xEE);
      u[i + 2] = _mm512_maskz_shuffle_ps(all, t[i + 1], t[i + 3], 0x44), u[i + 3] = _mm512_maskz_shuffle_ps(all, t[i + 1], t[i + 3], 0xEE);
    }
    float* o = reinterpret_cast<float*>(d);
    for (int k = 0; k < 4; ++k) {  // pair k: lanes 0 of u[k], u[4 + k] (rows 0 .. 7), lanes 2 (rows 8 .. 15)
      _mm512_store_ps(o + k * ld, _mm512_permutex2var_ps(u[k], lanes0, u[4 + k]));
      _mm512_store_ps(o + (4 + k) * ld, _mm512_permutex2var_ps(u[k], lanes1, u[4 + k]));
    }
  }
  static V load(const Bf16Pair* p) { return reinterpret_cast<V>(_mm512_loadu_si512(p)); }
  static V bcast(const Bf16Pair* p) { return reinterpret_cast<V>(_mm512_set1_epi32(int(*p))); }
  static __m512 madd(V g, V x, __m512 acc) { return _mm512_dpbf16_ps(acc, g, x); }
};

}  // namespace

void winograd_wgrad_dw_avx512bf16(const WinoWgradPlan& p) { WinoWgradSimd<Bf16Ops>::fill(p); }

}  // namespace genudc::conv3d_detail
