// Auction bid scan, AVX-512: per lane running (smallest, its index, second smallest) of cost + price.
// GCC 12's AVX-512 headers trip -Wuninitialized on their own _mm512_undefined_* temporaries.
#pragma GCC diagnostic ignored "-Wuninitialized"
#include <immintrin.h>

#include <algorithm>
#include <cmath>
#include <cstdint>

#include "emd.h"

namespace genudc::detail {

namespace {

// Horizontal minima by halving.
float hmin(__m512 v) {
  const __m256 a = _mm512_castps512_ps256(_mm512_min_ps(v, _mm512_shuffle_f32x4(v, v, 0x4E)));
  __m128 b = _mm_min_ps(_mm256_castps256_ps128(a), _mm256_extractf128_ps(a, 1));
  b = _mm_min_ps(b, _mm_movehl_ps(b, b));
  return _mm_cvtss_f32(_mm_min_ss(b, _mm_shuffle_ps(b, b, 1)));
}
int hmin(__m512i v) {
  const __m256i a = _mm512_castsi512_si256(_mm512_min_epi32(v, _mm512_shuffle_i32x4(v, v, 0x4E)));
  __m128i b = _mm_min_epi32(_mm256_castsi256_si128(a), _mm256_extracti128_si256(a, 1));
  b = _mm_min_epi32(b, _mm_shuffle_epi32(b, 0x4E));
  return _mm_cvtsi128_si32(_mm_min_epi32(b, _mm_shuffle_epi32(b, 0xB1)));
}

// Lanes -> (smallest value, lowest index attaining it, second smallest). Lane indices are distinct.
TwoMin reduce_lanes(__m512 m1, __m512 m2, __m512i arg) {
  TwoMin r;
  r.best = hmin(m1);
  const __mmask16 at_best = _mm512_cmp_ps_mask(m1, _mm512_set1_ps(r.best), _CMP_EQ_OQ);
  r.arg = hmin(_mm512_mask_blend_epi32(at_best, _mm512_set1_epi32(INT32_MAX), arg));
  const __mmask16 lane = _mm512_mask_cmpeq_epi32_mask(at_best, arg, _mm512_set1_epi32(r.arg));
  const float others = hmin(_mm512_mask_blend_ps(lane, m1, _mm512_set1_ps(INFINITY)));
  r.second = std::min(hmin(m2), others);
  return r;
}

}  // namespace

TwoMin row_two_min_avx512(const float* cost, const float* price, int n, float* values) {
  __m512 m1 = _mm512_set1_ps(INFINITY), m2 = m1;
  __m512i idx = _mm512_setzero_si512(), j = _mm512_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15);
  const __m512i step = _mm512_set1_epi32(16);
  for (int k = 0; k < n; k += 16) {
    const __m512 v = _mm512_add_ps(_mm512_loadu_ps(cost + k), _mm512_loadu_ps(price + k));
    _mm512_storeu_ps(values + k, v);
    const __mmask16 lt = _mm512_cmp_ps_mask(v, m1, _CMP_LT_OQ);
    m2 = _mm512_min_ps(m2, _mm512_max_ps(m1, v));
    m1 = _mm512_min_ps(m1, v);
    idx = _mm512_mask_blend_epi32(lt, idx, j);
    j = _mm512_add_epi32(j, step);
  }
  return reduce_lanes(m1, m2, idx);
}

TwoMin candidates_two_min_avx512(const float* cost, const uint16_t* idx, const float* price, int count) {
  const __m512 inf = _mm512_set1_ps(INFINITY);
  __m512 m1 = inf, m2 = inf;
  __m512i arg = _mm512_set1_epi32(-1);
  for (int k = 0; k < count; k += 16) {
    const __mmask16 valid = count - k >= 16 ? __mmask16(0xFFFF) : __mmask16((1u << (count - k)) - 1);
    const __m512i j = _mm512_cvtepu16_epi32(_mm256_maskz_loadu_epi16(valid, idx + k));
    const __m512 p = _mm512_mask_i32gather_ps(inf, valid, j, price, 4);
    const __m512 v = _mm512_mask_add_ps(inf, valid, _mm512_maskz_loadu_ps(valid, cost + k), p);
    const __mmask16 lt = _mm512_cmp_ps_mask(v, m1, _CMP_LT_OQ);
    m2 = _mm512_min_ps(m2, _mm512_max_ps(m1, v));
    m1 = _mm512_min_ps(m1, v);
    arg = _mm512_mask_blend_epi32(lt, arg, j);
  }
  return reduce_lanes(m1, m2, arg);
}

int collect_below_avx512(const float* values, const float* cost, int n, float tau, int limit, uint16_t* idx, float* cost_out) {
  const __m512 t = _mm512_set1_ps(tau);
  const __m512i lane = _mm512_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15);
  int c = 0;
  for (int k = 0; k < n && c <= limit; k += 16) {
    const __mmask16 valid = n - k >= 16 ? __mmask16(0xFFFF) : __mmask16((1u << (n - k)) - 1);
    const __mmask16 below = _mm512_mask_cmp_ps_mask(valid, _mm512_maskz_loadu_ps(valid, values + k), t, _CMP_LE_OQ);
    // No branch on `below` (hits are sparse and random: a branch mispredicts). Compress in registers, then a plain store (a compressing store to memory is slow on Intel and
    // AMD); the caller's buffers have 16 spare slots.
    _mm256_storeu_si256(reinterpret_cast<__m256i*>(idx + c),
                        _mm512_cvtepi32_epi16(_mm512_maskz_compress_epi32(below, _mm512_add_epi32(lane, _mm512_set1_epi32(k)))));
    _mm512_storeu_ps(cost_out + c, _mm512_maskz_compress_ps(below, _mm512_maskz_loadu_ps(valid, cost + k)));
    c += __builtin_popcount(below);
  }
  return c;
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
