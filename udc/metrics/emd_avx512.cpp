// Auction bid scan, AVX-512: per lane running (smallest, its index, second smallest) of cost + price.
#include <immintrin.h>

#include <cmath>

#include "emd.h"

namespace genudc::detail {

TwoMin row_two_min_avx512(const float* cost, const float* price, int n) {
  __m512 m1 = _mm512_set1_ps(INFINITY), m2 = m1;
  __m512i idx = _mm512_setzero_si512(), j = _mm512_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15);
  const __m512i step = _mm512_set1_epi32(16);
  for (int k = 0; k < n; k += 16) {
    const __m512 v = _mm512_add_ps(_mm512_loadu_ps(cost + k), _mm512_loadu_ps(price + k));
    const __mmask16 lt = _mm512_cmp_ps_mask(v, m1, _CMP_LT_OQ);
    m2 = _mm512_min_ps(m2, _mm512_max_ps(m1, v));
    m1 = _mm512_min_ps(m1, v);
    idx = _mm512_mask_blend_epi32(lt, idx, j);
    j = _mm512_add_epi32(j, step);
  }
  alignas(64) float a1[16], a2[16];
  alignas(64) int ai[16];
  _mm512_store_ps(a1, m1);
  _mm512_store_ps(a2, m2);
  _mm512_store_si512(ai, idx);
  TwoMin r{INFINITY, INFINITY, 0};
  int lane = 0;
  for (int l = 0; l < 16; ++l)
    if (a1[l] < r.best || (a1[l] == r.best && ai[l] < r.arg)) {
      r.best = a1[l];
      r.arg = ai[l];
      lane = l;
    }
  for (int l = 0; l < 16; ++l) {
    r.second = std::fmin(r.second, a2[l]);
    if (l != lane) r.second = std::fmin(r.second, a1[l]);
  }
  return r;
}

void distance_row_avx512(float px, float py, float pz, const float* bx, const float* by, const float* bz, int m, float* out) {
  const __m512 x = _mm512_set1_ps(px), y = _mm512_set1_ps(py), z = _mm512_set1_ps(pz);
  for (int j = 0; j < m; j += 16) {
    const __m512 dx = _mm512_sub_ps(x, _mm512_loadu_ps(bx + j)), dy = _mm512_sub_ps(y, _mm512_loadu_ps(by + j)),
                 dz = _mm512_sub_ps(z, _mm512_loadu_ps(bz + j));
    _mm512_storeu_ps(out + j, _mm512_sqrt_ps(_mm512_fmadd_ps(dz, dz, _mm512_fmadd_ps(dy, dy, _mm512_mul_ps(dx, dx)))));
  }
}

}  // namespace genudc::detail
