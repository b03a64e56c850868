// Machine limits the benchmarks report against: the FP32 FMA peak (a register-only FMA loop with
// 16 independent accumulators per thread) and the streaming memory bandwidth (a large copy).
#pragma once
#include "tensor/cpu.h"

namespace genudc {

double measure_fma_peak_gflops(Isa isa, int threads);  // best of a few 0.1 s runs
double measure_copy_bandwidth_gbs(int threads);       // bytes read + written per second, 256 MiB copy

namespace fma_peak_detail {
double fma_loop_avx512(long iters, float seed);  // returns a checksum (keeps the loop alive)
double fma_loop_avx2(long iters, float seed);
}  // namespace fma_peak_detail

}  // namespace genudc
