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
// The round trip of a cache line between two threads (one stores, the other answers), the best of
// 20 1000-trip averages (at most 0.2 s), in ns; on 2 threads whatever the thread count; NaN on a
// 1-CPU machine or when no batch completed. The state probe of the 2-core VM (docs/kernels.md
// "Session 14: the stride-2 position effect"): ~60 ns when its two vCPUs share an L3, ~300 ns when
// they do not (the state where genudc's kernels run up to 2x slower). Robust to load: a batch
// completes at that speed only while both threads run.
double measure_core_round_trip_ns();
// The bf16 peak (vdpbf16ps, 2 FLOP per bf16 product), as the FMA one; needs has_avx512_bf16().
double measure_bf16_peak_gflops(int threads, bool cpu_clock = false);

namespace fma_peak_detail {
constexpr int fma_chains(int lanes) { return lanes == 16 ? 16 : 12; }
double fma_loop_avx512(long iters, float seed);  // returns a checksum (keeps the loop alive)
double fma_loop_avx2(long iters, float seed);
double dpbf16_loop_avx512bf16(long iters, float seed);
}  // namespace fma_peak_detail

}  // namespace genudc
