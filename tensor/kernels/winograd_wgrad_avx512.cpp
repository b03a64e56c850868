// Winograd F(2x2x2, 3x3x3) backward-weights, the fp32 AVX-512 part (winograd_wgrad.h): the driver of
// winograd_wgrad_simd.h on fp32 items, one FMA per tile and 16 channel pairs.
#include "winograd_wgrad_simd.h"

namespace genudc::conv3d_detail {

namespace {

struct Fp32Ops {
  using Item = float;
  using V = __m512;
  static constexpr int kTiles = 1;
  static constexpr int kStageQ = 16 * 16;
  static int slot(int j) { return 16 * j; }
  static void put_tiles(float* dst, __m512 v) { _mm512_store_ps(dst, v); }
  // d[t * ld + j] = s[j * 16 + t] for t, j < 16: a 16 x 16 transpose (unpacks and shuffles within the
  // 128-bit lanes, then two rounds of lane shuffles).
  static void transpose_rows(const float* s, float* d, int64_t ld) {
    const __mmask16 all = 0xffff;  // maskz forms: GCC 12 warns of the plain ones' undefined pass-through
    __m512 t[16], u[16];
    for (int i = 0; i < 16; i += 2) {
      const __m512 r0 = _mm512_load_ps(s + i * 16), r1 = _mm512_load_ps(s + i * 16 + 16);
      t[i] = _mm512_maskz_unpacklo_ps(all, r0, r1), t[i + 1] = _mm512_maskz_unpackhi_ps(all, r0, r1);
    }
    for (int i = 0; i < 16; i += 4) {  // u[i + k], 128-bit lane l: element 4l + k of rows i .. i + 3
      u[i] = _mm512_maskz_shuffle_ps(all, t[i], t[i + 2], 0x44), u[i + 1] = _mm512_maskz_shuffle_ps(all, t[i], t[i + 2], 0xEE);
      u[i + 2] = _mm512_maskz_shuffle_ps(all, t[i + 1], t[i + 3], 0x44), u[i + 3] = _mm512_maskz_shuffle_ps(all, t[i + 1], t[i + 3], 0xEE);
    }
    for (int k = 0; k < 4; ++k) {  // column 4l + k: lane l of u[k], u[4 + k], u[8 + k], u[12 + k]
      const __m512 v0 = _mm512_maskz_shuffle_f32x4(all, u[k], u[4 + k], 0x44), v1 = _mm512_maskz_shuffle_f32x4(all, u[k], u[4 + k], 0xEE);
      const __m512 w0 = _mm512_maskz_shuffle_f32x4(all, u[8 + k], u[12 + k], 0x44), w1 = _mm512_maskz_shuffle_f32x4(all, u[8 + k], u[12 + k], 0xEE);
      _mm512_store_ps(d + k * ld, _mm512_maskz_shuffle_f32x4(all, v0, w0, 0x88));
      _mm512_store_ps(d + (4 + k) * ld, _mm512_maskz_shuffle_f32x4(all, v0, w0, 0xDD));
      _mm512_store_ps(d + (8 + k) * ld, _mm512_maskz_shuffle_f32x4(all, v1, w1, 0x88));
      _mm512_store_ps(d + (12 + k) * ld, _mm512_maskz_shuffle_f32x4(all, v1, w1, 0xDD));
    }
  }
  static V load(const float* p) { return _mm512_loadu_ps(p); }
  static V bcast(const float* p) { return _mm512_set1_ps(*p); }
  static __m512 madd(V g, V x, __m512 acc) { return _mm512_fmadd_ps(g, x, acc); }
};

}  // namespace

void winograd_wgrad_dw_avx512(const WinoWgradPlan& p) { WinoWgradSimd<Fp32Ops>::fill(p); }

}  // namespace genudc::conv3d_detail
