// The pairing step of pack_grid_pairs_x (conv3d_pack.h) with AVX-512: 16 pairs a vector (rows of 16-channel
// positions; other rows 8 a vector, bf16_pairs).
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
}  // namespace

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
