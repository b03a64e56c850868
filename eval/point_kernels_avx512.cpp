// Point kernels instantiated for AVX-512 (this TU is built with the AVX-512 flags). Two kernels need
// masked loads, a masked gather and register compress, which xsimd 8 does not offer; they are
// written with intrinsics here and reuse the driver's lane reduction.
// GCC 12's AVX-512 headers trip -Wuninitialized on their own _mm512_undefined_* temporaries.
#pragma GCC diagnostic ignored "-Wuninitialized"
#include <immintrin.h>

#include "point_kernels_drivers.h"
#include "point_kernels_simd.h"

namespace genudc::point_kernels_detail {

namespace {

using S = PointSimd<xsimd::avx512bw>;

__mmask16 first_lanes(int count) { return count >= 16 ? __mmask16(0xFFFF) : __mmask16((1u << count) - 1); }

TwoMin candidates_two_min(const float* cost, const uint16_t* idx, const float* price, int count) {
  const __m512 inf = _mm512_set1_ps(INFINITY);
  __m512 m1 = inf, m2 = inf;
  __m512i arg = _mm512_set1_epi32(-1);
  for (int k = 0; k < count; k += 16) {
    const __mmask16 valid = first_lanes(count - k);
    const __m512i j = _mm512_cvtepu16_epi32(_mm256_maskz_loadu_epi16(valid, idx + k));
    const __m512 p = _mm512_mask_i32gather_ps(inf, valid, j, price, 4);
    const __m512 v = _mm512_mask_add_ps(inf, valid, _mm512_maskz_loadu_ps(valid, cost + k), p);
    const __mmask16 lt = _mm512_cmp_ps_mask(v, m1, _CMP_LT_OQ);
    m2 = _mm512_min_ps(m2, _mm512_max_ps(m1, v));
    m1 = _mm512_min_ps(m1, v);
    arg = _mm512_mask_blend_epi32(lt, arg, j);
  }
  return S::reduce(S::B(m1), S::B(m2), S::B(_mm512_cvtepi32_ps(arg)));
}

int collect_below(const float* values, const float* cost, int n, float tau, int limit, uint16_t* idx, float* cost_out) {
  const __m512 t = _mm512_set1_ps(tau);
  const __m512i lane = _mm512_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15);
  int c = 0;
  for (int k = 0; k < n && c <= limit; k += 16) {
    const __mmask16 valid = first_lanes(n - k);
    const __mmask16 below = _mm512_mask_cmp_ps_mask(valid, _mm512_maskz_loadu_ps(valid, values + k), t, _CMP_LE_OQ);
    // No branch on `below` (hits are sparse and random: a branch mispredicts). Compress in registers,
    // then a plain store (a compressing store to memory is slow on Intel and AMD); the caller's
    // buffers have 16 spare slots.
    _mm256_storeu_si256(reinterpret_cast<__m256i*>(idx + c),
                        _mm512_cvtepi32_epi16(_mm512_maskz_compress_epi32(below, _mm512_add_epi32(lane, _mm512_set1_epi32(k)))));
    _mm512_storeu_ps(cost_out + c, _mm512_maskz_compress_ps(below, _mm512_maskz_loadu_ps(valid, cost + k)));
    c += __builtin_popcount(below);
  }
  return c;
}

}  // namespace

const PointKernels& kernels_avx512() {
  static const PointKernels k{S::distance_row, S::row_two_min, candidates_two_min, collect_below, S::chamfer_minima};
  return k;
}

}  // namespace genudc::point_kernels_detail
