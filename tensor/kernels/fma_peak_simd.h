// The FMA loop of fma_peak.h, over the xsimd Arch: independent accumulator chains (the FMA latency
// is 4 cycles and there are two FMA pipes, so >= 8 chains are needed to saturate them): 16 with 32
// zmm registers, 12 with the 16 ymm registers of AVX2 (16 chains + 2 constants would spill).
#pragma once
#include <xsimd/xsimd.hpp>

#include "fma_peak.h"

namespace genudc::fma_peak_detail {

template <class Arch>
double fma_loop(long iters, float seed) {
  using B = xsimd::batch<float, Arch>;
  constexpr int kChains = fma_chains(B::size);
  B acc[kChains];
  for (int i = 0; i < kChains; ++i) acc[i] = B(seed + 0.001f * i);
  const B a(0.999999f), c(1e-7f);
  for (long it = 0; it < iters; ++it)
    for (int i = 0; i < kChains; ++i) acc[i] = xsimd::fma(acc[i], a, c);
  B sum = acc[0];
  for (int i = 1; i < kChains; ++i) sum += acc[i];
  return double(xsimd::hadd(sum));
}

}  // namespace genudc::fma_peak_detail
