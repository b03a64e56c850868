// The FMA loop of fma_peak.h, over the xsimd Arch: 16 independent accumulator chains (the FMA
// latency is 4 cycles and there are two FMA pipes, so >= 8 chains are needed to saturate them).
#pragma once
#include <xsimd/xsimd.hpp>

namespace genudc::fma_peak_detail {

template <class Arch>
double fma_loop(long iters, float seed) {
  using B = xsimd::batch<float, Arch>;
  B acc[16];
  for (int i = 0; i < 16; ++i) acc[i] = B(seed + 0.001f * i);
  const B a(0.999999f), c(1e-7f);
  for (long it = 0; it < iters; ++it)
    for (int i = 0; i < 16; ++i) acc[i] = xsimd::fma(acc[i], a, c);
  B sum = acc[0];
  for (int i = 1; i < 16; ++i) sum += acc[i];
  return double(xsimd::hadd(sum));
}

}  // namespace genudc::fma_peak_detail
