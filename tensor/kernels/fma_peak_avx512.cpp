#include "fma_peak.h"
#include "fma_peak_simd.h"

namespace genudc::fma_peak_detail {
double fma_loop_avx512(long iters, float seed) { return fma_loop<xsimd::avx512bw>(iters, seed); }
}  // namespace genudc::fma_peak_detail
