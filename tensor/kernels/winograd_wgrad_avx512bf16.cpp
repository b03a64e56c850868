// Winograd F(2x2x2, 3x3x3) backward-weights, the bf16 part (winograd_wgrad.h), for CPUs with
// AVX512-BF16: the driver of winograd_wgrad_simd.h on bf16 pairs along the tiles. The transforms stay
// fp32 and are rounded as they are stored, tile 2k in the low and tile 2k + 1 in the high half of item
// k; one vdpbf16ps = 2 tiles x 16 channel pairs, fp32 accumulation. The rounding is vcvtneps2bf16's, as
// in the bf16 Winograd forward (winograd_avx512bf16.cpp): bf16_from_float's (nearest, ties to even, NaN
// quiet) except that fp32 denormals flush to zero, and vdpbf16ps reads bf16 denormals as zero anyway,
// so only transforms in [2^-126 - 2^-134, 2^-126) (rounded up to the smallest normal by bf16.h) differ.
// bf16.h's integer form in its place: 1.04-1.12x the kernel time (session 12, docs/kernels.md). This TU is built with the AVX-512 flags plus -mavx512bf16 and runs only where
// has_avx512_bf16(); the inline fp32 helpers it shares with the AVX-512 TUs hold no AVX512-BF16
// instruction (see conv3d_avx512bf16.cpp).
#include "conv3d_plan.h"
#include "winograd_wgrad_simd.h"

namespace genudc::conv3d_detail {

namespace {

struct Bf16Ops {
  using Item = Bf16Pair;
  using V = __m512bh;  // 16 bf16 pairs
  static constexpr int kTiles = 2;
  // 16 tiles rounded by vcvtneps2bf16, in order: 8 pairs (tile 2k low, 2k + 1 high).
  static void put_tiles(Bf16Pair* dst, __m512 v) {
    _mm256_storeu_si256(reinterpret_cast<__m256i*>(dst), reinterpret_cast<__m256i>(_mm512_cvtneps_pbh(v)));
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
