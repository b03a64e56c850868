// bf16 (bfloat16): the upper 16 bits of an IEEE fp32 (sign, 8-bit exponent, 7-bit mantissa), kept as
// uint16_t bits. The bf16 kernels (conv3d_bf16.cpp) round their operands with these helpers and
// accumulate in fp32.
#pragma once
#include <cstdint>
#include <cstring>

namespace genudc {

// True when the bf16 kernels (AVX512-BF16 `vdpbf16ps`, *_avx512bf16.cpp) can run: best_isa() is
// AVX-512 (so GENUDC_ISA=avx2 turns them off too) and the CPU has AVX512_BF16.
bool has_avx512_bf16();

// fp32 -> bf16, round to nearest, ties to even (the scalar reference). NaN stays NaN (quiet bit set,
// sign kept); infinities and denormals are kept (no flush to zero); finite values above the largest
// bf16 round to infinity, as IEEE rounding does.
inline uint16_t bf16_from_float(float f) {
  uint32_t u;
  std::memcpy(&u, &f, sizeof u);
  if ((u & 0x7fffffffu) > 0x7f800000u) return uint16_t((u >> 16) | 0x40u);
  return uint16_t((u + 0x7fffu + ((u >> 16) & 1u)) >> 16);
}

inline float float_from_bf16(uint16_t h) {
  const uint32_t u = uint32_t(h) << 16;
  float f;
  std::memcpy(&f, &u, sizeof f);
  return f;
}

inline float bf16_round(float f) { return float_from_bf16(bf16_from_float(f)); }

// Two bf16 in one 32-bit item, `lo` in the low half: the operand pairs of vdpbf16ps.
inline uint32_t bf16_pair(float lo, float hi) { return uint32_t(bf16_from_float(lo)) | uint32_t(bf16_from_float(hi)) << 16; }

// The same roundings over arrays, 8 at a time with AVX2 (bit-identical to the scalar ones):
// dst[i] = bf16_from_float(src[i]), and dst[i] = bf16_pair(lo[i], hi ? hi[i] : 0) for i < n.
void bf16_from_float(const float* src, int64_t n, uint16_t* dst);
void bf16_pairs(const float* lo, const float* hi, int64_t n, uint32_t* dst);
// An 8 x 8 block of pairs along rows, stored transposed: dst[kk * ldd + i] =
// bf16_pair(src[i * ld + 2 kk], src[i * ld + 2 kk + 1]) for i, kk < 8 (8 rows of 16 floats: the bf16
// GEMM's transposed B), same bits.
void bf16_pairs_8x8_transposed(const float* src, int64_t ld, uint32_t* dst, int64_t ldd);

}  // namespace genudc
