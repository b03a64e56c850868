// Machine limits the benchmarks report against: the FP32 FMA peak (a register-only FMA loop with
// 16 independent accumulators per thread) and the streaming memory bandwidth (a large copy).
#pragma once
#include "tensor/cpu.h"

namespace genudc {

// Best of a few runs. cpu_clock: time by the calling thread's CPU clock (threads must be 1): on a
// shared, oversubscribed machine that measures the core, not the queue.
double measure_fma_peak_gflops(Isa isa, int threads, bool cpu_clock = false);
double thread_cpu_seconds();  // CLOCK_THREAD_CPUTIME_ID
double measure_copy_bandwidth_gbs(int threads, bool cpu_clock = false);  // bytes read + written per s, 256 MiB copy
// The bf16 peak (vdpbf16ps, 2 FLOP per bf16 product), as the FMA one; needs has_avx512_bf16().
double measure_bf16_peak_gflops(int threads, bool cpu_clock = false);

namespace fma_peak_detail {
constexpr int fma_chains(int lanes) { return lanes == 16 ? 16 : 12; }
double fma_loop_avx512(long iters, float seed);  // returns a checksum (keeps the loop alive)
double fma_loop_avx2(long iters, float seed);
double dpbf16_loop_avx512bf16(long iters, float seed);
}  // namespace fma_peak_detail

}  // namespace genudc
