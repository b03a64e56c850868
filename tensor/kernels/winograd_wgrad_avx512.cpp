// Winograd F(2x2x2, 3x3x3) backward-weights, the fp32 AVX-512 part (winograd_wgrad.h): the driver of
// winograd_wgrad_simd.h on fp32 items, one FMA per tile and 16 channel pairs.
#include "winograd_wgrad_simd.h"

namespace genudc::conv3d_detail {

namespace {

struct Fp32Ops {
  using Item = float;
  using V = __m512;
  static constexpr int kTiles = 1;
  static void put(float* dst, __m512 v, int) { _mm512_store_ps(dst, v); }
  static void put_tiles(float* dst, __m512 v) { _mm512_store_ps(dst, v); }
  static V load(const float* p) { return _mm512_loadu_ps(p); }
  static V bcast(const float* p) { return _mm512_set1_ps(*p); }
  static __m512 madd(V g, V x, __m512 acc) { return _mm512_fmadd_ps(g, x, acc); }
};

}  // namespace

void winograd_wgrad_dw_avx512(const WinoWgradPlan& p) { WinoWgradSimd<Fp32Ops>::fill(p); }

}  // namespace genudc::conv3d_detail
