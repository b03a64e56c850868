// fp32 -> bf16 16 lanes at a time with AVX-512 integer operations, bit-identical to bf16_from_float
// (bf16.h; bf16.cpp's AVX2 loops are the 8-lane form). Not vcvtne2ps2bf16, which flushes denormals.
// Only for files built with the AVX-512 flags (*_avx512*.cpp).
#pragma once
#include <immintrin.h>

#include <cstdint>

namespace genudc {

// 16 fp32 (bits) -> their bf16 in the low halves of the 32-bit lanes. (The shifts in their all-lanes
// zero-masked form, the same instruction: inlined into pack_weight_pairs16_avx512, GCC 12's unmasked form
// warned of its undefined pass-through operand under -Wall.)
inline __m512i bf16_round16(__m512i u) {
  const __m512i hi = _mm512_maskz_srli_epi32(0xffff, u, 16);
  const __m512i lsb = _mm512_and_si512(hi, _mm512_set1_epi32(1));
  const __m512i rounded =
      _mm512_maskz_srli_epi32(0xffff, _mm512_add_epi32(_mm512_add_epi32(u, _mm512_set1_epi32(0x7fff)), lsb), 16);
  const __mmask16 nan = _mm512_cmpgt_epi32_mask(_mm512_and_si512(u, _mm512_set1_epi32(0x7fffffff)), _mm512_set1_epi32(0x7f800000));
  return _mm512_mask_mov_epi32(rounded, nan, _mm512_or_si512(hi, _mm512_set1_epi32(0x40)));
}

// bf16_pair(lo[i], hi[i]) (hi null: 0) in the 16 lanes of m, the other lanes 0 (not loaded).
inline __m512i bf16_pairs16(const float* lo, const float* hi, __mmask16 m) {
  const __m512i l = bf16_round16(_mm512_maskz_loadu_epi32(m, lo));
  const __m512i h = hi ? _mm512_slli_epi32(bf16_round16(_mm512_maskz_loadu_epi32(m, hi)), 16) : _mm512_setzero_si512();
  return _mm512_or_si512(l, h);
}
// dst[i] = bf16_pair(lo[i], hi[i]) for the 16 lanes of m (others: loaded as zero, stored as 0).
inline void bf16_pairs16(const float* lo, const float* hi, __mmask16 m, uint32_t* dst) {
  _mm512_storeu_si512(dst, bf16_pairs16(lo, hi, m));
}

#ifdef __AVX512BF16__
// The pairs (lo[c], hi[c]) of 16 lanes (lo in the low half of each 32-bit item) by vcvtne2ps2bf16, then
// vpermw interleaving its two halves: bf16_round16's bits, except that denormal inputs become zero.
// Only for files built with -mavx512bf16.
inline __m512i bf16_pairs_ne2(__m512 lo, __m512 hi) {
  const __m512i both = reinterpret_cast<__m512i>(_mm512_cvtne2ps_pbh(hi, lo));  // lo's 16 bf16, then hi's
  const __m512i order = _mm512_set_epi16(31, 15, 30, 14, 29, 13, 28, 12, 27, 11, 26, 10, 25, 9, 24, 8, 23, 7, 22, 6,
                                         21, 5, 20, 4, 19, 3, 18, 2, 17, 1, 16, 0);
  return _mm512_permutexvar_epi16(order, both);
}
#endif

}  // namespace genudc
