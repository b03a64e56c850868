// The bf16 multiply-add peak loop (vdpbf16ps: 32 multiply-adds per instruction), 16 independent
// accumulator chains like the fp32 loop. Built with -mavx512bf16; run only where has_avx512_bf16().
#include <immintrin.h>

#include "fma_peak.h"

namespace genudc::fma_peak_detail {

double dpbf16_loop_avx512bf16(long iters, float seed) {
  constexpr int kChains = 16;
  __m512 acc[kChains];
  for (int i = 0; i < kChains; ++i) acc[i] = _mm512_set1_ps(seed + 0.001f * i);
  const __m512bh a = _mm512_cvtne2ps_pbh(_mm512_set1_ps(1e-3f), _mm512_set1_ps(1e-3f));
  for (long it = 0; it < iters; ++it)
    for (int i = 0; i < kChains; ++i) acc[i] = _mm512_dpbf16_ps(acc[i], a, a);
  __m512 sum = acc[0];
  for (int i = 1; i < kChains; ++i) sum = _mm512_add_ps(sum, acc[i]);
  alignas(64) float lanes[16];
  _mm512_store_ps(lanes, sum);
  double total = 0.0;
  for (float v : lanes) total += v;
  return total;
}

}  // namespace genudc::fma_peak_detail
