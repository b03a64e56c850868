// fp32 -> bf16 16 lanes at a time with AVX-512 integer operations, bit-identical to bf16_from_float
// (bf16.h; bf16.cpp's AVX2 loops are the 8-lane form). Not vcvtne2ps2bf16, which flushes denormals.
// Only for files built with the AVX-512 flags (*_avx512*.cpp).
#pragma once
#include <immintrin.h>

#include <cstdint>

namespace genudc {

// 16 fp32 (bits) -> their bf16 in the low halves of the 32-bit lanes.
inline __m512i bf16_round16(__m512i u) {
  const __m512i hi = _mm512_srli_epi32(u, 16);
  const __m512i lsb = _mm512_and_si512(hi, _mm512_set1_epi32(1));
  const __m512i rounded = _mm512_srli_epi32(_mm512_add_epi32(_mm512_add_epi32(u, _mm512_set1_epi32(0x7fff)), lsb), 16);
  const __mmask16 nan = _mm512_cmpgt_epi32_mask(_mm512_and_si512(u, _mm512_set1_epi32(0x7fffffff)), _mm512_set1_epi32(0x7f800000));
  return _mm512_mask_mov_epi32(rounded, nan, _mm512_or_si512(hi, _mm512_set1_epi32(0x40)));
}

// dst[i] = bf16_pair(lo[i], hi[i]) for the 16 lanes of m (others: loaded as zero, stored as 0).
inline void bf16_pairs16(const float* lo, const float* hi, __mmask16 m, uint32_t* dst) {
  const __m512i l = bf16_round16(_mm512_maskz_loadu_epi32(m, lo));
  const __m512i h = hi ? _mm512_slli_epi32(bf16_round16(_mm512_maskz_loadu_epi32(m, hi)), 16) : _mm512_setzero_si512();
  _mm512_storeu_si512(dst, _mm512_or_si512(l, h));
}

}  // namespace genudc
