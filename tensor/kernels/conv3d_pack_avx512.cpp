// The pairing step of pack_grid_pairs_x (conv3d_pack.h) with AVX-512: 16 pairs a vector (rows of 16-channel
// positions; other rows 8 a vector, bf16_pairs); the full 16 x 16 weight chunks of pack_weights.
#include <immintrin.h>

#include <algorithm>

#include "bf16.h"
#include "bf16_avx512.h"
#include "conv3d_pack.h"

namespace genudc::conv3d_detail {

namespace {
// d[i] = bf16_pair(lo[i], hi ? hi[i] : 0) for i < n, 16 at a time (a masked last vector).
void pairs16(const float* lo, const float* hi, int64_t n, Bf16Pair* d) {
  int64_t i = 0;
  for (; i + 16 <= n; i += 16) bf16_pairs16(lo + i, hi ? hi + i : nullptr, 0xffff, d + i);
  if (i < n) {
    const __mmask16 m = __mmask16((1u << (n - i)) - 1);
    _mm512_mask_storeu_epi32(d + i, m, bf16_pairs16(lo + i, hi ? hi + i : nullptr, m));
  }
}
// r[i][j] -> r[j][i] for i, j < 16: pairs of rows, then pairs of pairs within 128-bit lanes, then the
// 128-bit lanes across 4 and 8 rows. (The all-lanes mask forms: GCC 12's unmasked ones warn of their
// undefined pass-through operand under -Wall. Forced inline: as a call, GCC kept r in memory, and the
// 256 -> 256 pack took 235-272 us instead of 167-191, 2 threads, w out of the caches.)
[[gnu::always_inline]] inline void transpose16x16(__m512 r[16]) {
  constexpr __mmask16 all = 0xffff;
  const auto unpacklo = [](__m512 a, __m512 b) { return _mm512_mask_unpacklo_ps(a, all, a, b); };
  const auto unpackhi = [](__m512 a, __m512 b) { return _mm512_mask_unpackhi_ps(a, all, a, b); };
  __m512 t[16];
  for (int i = 0; i < 16; i += 2) t[i] = unpacklo(r[i], r[i + 1]), t[i + 1] = unpackhi(r[i], r[i + 1]);
  for (int i = 0; i < 16; i += 4) {
    r[i] = _mm512_mask_shuffle_ps(t[i], all, t[i], t[i + 2], 0x44);
    r[i + 1] = _mm512_mask_shuffle_ps(t[i], all, t[i], t[i + 2], 0xEE);
    r[i + 2] = _mm512_mask_shuffle_ps(t[i + 1], all, t[i + 1], t[i + 3], 0x44);
    r[i + 3] = _mm512_mask_shuffle_ps(t[i + 1], all, t[i + 1], t[i + 3], 0xEE);
  }
  for (int i = 0; i < 16; i += 8)
    for (int j = 0; j < 4; ++j) {
      t[i + j] = _mm512_mask_shuffle_f32x4(r[i + j], all, r[i + j], r[i + j + 4], 0x88);
      t[i + j + 4] = _mm512_mask_shuffle_f32x4(r[i + j], all, r[i + j], r[i + j + 4], 0xDD);
    }
  for (int j = 0; j < 8; ++j) {
    r[j] = _mm512_mask_shuffle_f32x4(t[j], all, t[j], t[j + 8], 0x88);
    r[j + 8] = _mm512_mask_shuffle_f32x4(t[j], all, t[j], t[j + 8], 0xDD);
  }
}

// The 16 items at pairs: their low (high = 0: stored) or high (high = 1: added) bf16 halves from v, rounded
// as bf16_pairs16 rounds.
[[gnu::always_inline]] inline void put_pair_half(Bf16Pair* pairs, __m512 v, int high) {
  const __m512i r = bf16_round16(_mm512_castps_si512(v));
  if (!high)
    _mm512_storeu_si512(pairs, r);
  else
    _mm512_storeu_si512(pairs, _mm512_or_si512(_mm512_loadu_si512(pairs), _mm512_maskz_slli_epi32(0xffff, r, 16)));
}

// For each input channel c < 16 of a full weight chunk (pack_weight_chunk16_avx512's taps, c_step):
// put(c, lo, hi) with lo[k], hi[k] taps k and 16 + k (k < 11) of the 16 outputs.
template <class Put>
[[gnu::always_inline]] inline void for_each_channel_transposed(const float* const taps[16], int64_t c_step, Put put) {
  for (int c = 0; c < 16; ++c) {
    __m512 lo[16], hi[16];  // taps 0 .. 15 and 16 .. 26 of output o
    for (int o = 0; o < 16; ++o) {
      const float* t = taps[o] + c * c_step;
      lo[o] = _mm512_loadu_ps(t), hi[o] = _mm512_maskz_loadu_ps(0x7ff, t + 16);
    }
    transpose16x16(lo);  // lo[k]: tap k of the 16 outputs
    transpose16x16(hi);
    put(c, lo, hi);
  }
}

}  // namespace

void pack_weight_chunk16_avx512(const float* const taps[16], int64_t c_step, float* chunk) {
  for_each_channel_transposed(taps, c_step, [chunk](int c, const __m512* lo, const __m512* hi) {
    float* d = chunk + c * 16;
    for (int k = 0; k < 16; ++k) _mm512_storeu_ps(d + k * 256, lo[k]);
    for (int k = 0; k < 11; ++k) _mm512_storeu_ps(d + (16 + k) * 256, hi[k]);
  });
}

void pack_weight_pairs16_avx512(const float* const taps[16], int64_t c_step, Bf16Pair* pairs) {
  // even c: the low halves of pair c / 2, odd c: its high halves
  for_each_channel_transposed(taps, c_step, [pairs](int c, const __m512* lo, const __m512* hi) {
    Bf16Pair* d = pairs + (c / 2) * 16;  // item (k, c / 2, o) at d[k * 128 + o]
    for (int k = 0; k < 16; ++k) put_pair_half(d + k * 128, lo[k], c % 2);
    for (int k = 0; k < 11; ++k) put_pair_half(d + (16 + k) * 128, hi[k], c % 2);
  });
}

void pair_row_avx512(const float* f, int X, int C, int step, int partner, int out_X, Bf16Pair* d) {
  // Positions of C % 16 != 0 floats (the Cin = 3 input conv's x) keep bf16_pairs' 8-wide AVX2 loop: the
  // 64-byte loads at 3-float steps took that pack 0.75-0.84 -> 1.19-1.31 ms in the paper-64 refiner 1
  // bf16 step (far state; docs/kernels.md "Session 17: the paired bf16 packs").
  const auto pairs = C % 16 ? bf16_pairs : pairs16;
  if (step == 1) {  // one run over the positions whose partner is in the row, then the rest
    const int full = std::max(0, std::min(out_X, X - partner));
    pairs(f, f + int64_t(partner) * C, int64_t(full) * C, d);
    pairs(f + int64_t(full) * C, nullptr, int64_t(out_X - full) * C, d + int64_t(full) * C);
    return;
  }
  for (int m = 0; m < out_X; ++m) {
    const int p = m * step, q = p + partner;
    pairs(f + int64_t(p) * C, q < X ? f + int64_t(q) * C : nullptr, C, d + int64_t(m) * C);
  }
}

}  // namespace genudc::conv3d_detail
