// The CPU check and the vectorised fp32 -> bf16 conversion (baseline AVX2 flags: the integer form
// of bf16_from_float).
#include "bf16.h"

#include <immintrin.h>

#include "tensor/cpu.h"
#include "transpose8.h"

namespace genudc {

bool has_avx512_bf16() {
  static const bool bf16 = best_isa() == Isa::avx512 && __builtin_cpu_supports("avx512bf16");
  return bf16;
}

namespace {
// 8 fp32 (bits) -> their bf16 in the low halves of the 32-bit lanes: bf16_from_float's integer form.
inline __m256i round8(__m256i u) {
  const __m256i hi = _mm256_srli_epi32(u, 16);
  const __m256i lsb = _mm256_and_si256(hi, _mm256_set1_epi32(1));
  const __m256i rounded = _mm256_srli_epi32(_mm256_add_epi32(_mm256_add_epi32(u, _mm256_set1_epi32(0x7fff)), lsb), 16);
  const __m256i nan = _mm256_cmpgt_epi32(_mm256_and_si256(u, _mm256_set1_epi32(0x7fffffff)), _mm256_set1_epi32(0x7f800000));
  return _mm256_blendv_epi8(rounded, _mm256_or_si256(hi, _mm256_set1_epi32(0x40)), nan);
}
inline __m256i load8(const float* p) { return _mm256_loadu_si256(reinterpret_cast<const __m256i*>(p)); }
}  // namespace

void bf16_from_float(const float* src, int64_t n, uint16_t* dst) {
  int64_t i = 0;
  for (; i + 8 <= n; i += 8) {
    const __m256i r = round8(load8(src + i));
    // 8 x u32 (each < 2^16) -> 8 x u16: packus works per 128-bit lane, the permute joins the lanes.
    const __m256i packed = _mm256_permute4x64_epi64(_mm256_packus_epi32(r, r), 0x08);
    _mm_storeu_si128(reinterpret_cast<__m128i*>(dst + i), _mm256_castsi256_si128(packed));
  }
  for (; i < n; ++i) dst[i] = bf16_from_float(src[i]);
}

void bf16_pairs(const float* lo, const float* hi, int64_t n, uint32_t* dst) {
  int64_t i = 0;
  for (; i + 8 <= n; i += 8) {
    const __m256i h = hi ? _mm256_slli_epi32(round8(load8(hi + i)), 16) : _mm256_setzero_si256();
    _mm256_storeu_si256(reinterpret_cast<__m256i*>(dst + i), _mm256_or_si256(round8(load8(lo + i)), h));
  }
  for (; i < n; ++i) dst[i] = bf16_pair(lo[i], hi ? hi[i] : 0.f);
}

void bf16_pairs_8x8_transposed(const float* src, int64_t ld, uint32_t* dst, int64_t ldd) {
  __m256 r[8];
  for (int i = 0; i < 8; ++i) {  // row i: 16 floats -> 16 bf16 in order = 8 pairs (k even in the low half)
    const __m256i a = round8(load8(src + i * ld)), b = round8(load8(src + i * ld + 8));
    r[i] = _mm256_castsi256_ps(_mm256_permute4x64_epi64(_mm256_packus_epi32(a, b), 0xD8));
  }
  transpose8x8(r);  // r[kk]: pair kk of the 8 rows
  for (int kk = 0; kk < 8; ++kk)
    _mm256_storeu_si256(reinterpret_cast<__m256i*>(dst + kk * ldd), _mm256_castps_si256(r[kk]));
}

}  // namespace genudc
