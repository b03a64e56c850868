#include "fma_peak.h"

#include <omp.h>
#include <pthread.h>
#include <sched.h>
#include <time.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstring>

#include "fma_peak_simd.h"
#include "tensor/tensor.h"

namespace genudc {

namespace fma_peak_detail {
double fma_loop_avx2(long iters, float seed) { return fma_loop<xsimd::fma3<xsimd::avx2>>(iters, seed); }
}  // namespace fma_peak_detail

namespace {
double seconds_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}
}  // namespace

double thread_cpu_seconds() {
  timespec t;
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &t);
  return double(t.tv_sec) + 1e-9 * double(t.tv_nsec);
}

namespace {
// Best of 5 runs of loop(iters) on `threads` threads; flops_per_iter per thread and iteration.
double best_gflops(double (*loop)(long, float), double flops_per_iter, int threads, bool cpu_clock) {
  const long iters = 2'000'000;
  double best = 0.0, sink = 0.0;
  for (int rep = 0; rep < 5; ++rep) {
    const auto t0 = std::chrono::steady_clock::now();
    const double c0 = thread_cpu_seconds();
#pragma omp parallel num_threads(threads) reduction(+ : sink)
    sink += loop(iters, float(omp_get_thread_num()));
    const double s = cpu_clock ? thread_cpu_seconds() - c0 : seconds_since(t0);
    best = std::max(best, double(iters) * flops_per_iter * threads / s * 1e-9);
  }
  return sink == 12345.678 ? 0.0 : best;  // sink keeps the loops from being optimised away
}
}  // namespace

double measure_fma_peak_gflops(Isa isa, int threads, bool cpu_clock) {
  const int lanes = isa == Isa::avx512 ? 16 : 8, chains = fma_peak_detail::fma_chains(lanes);
  return best_gflops(isa == Isa::avx512 ? fma_peak_detail::fma_loop_avx512 : fma_peak_detail::fma_loop_avx2,
                     double(chains) * lanes * 2, threads, cpu_clock);  // x chains x lanes x 2 flops
}

double measure_bf16_peak_gflops(int threads, bool cpu_clock) {
  return best_gflops(fma_peak_detail::dpbf16_loop_avx512bf16, 16.0 * 32 * 2, threads, cpu_clock);
}

double measure_copy_bandwidth_gbs(int threads, bool cpu_clock) {
  const int64_t n = int64_t(64) << 20;  // 64 Mi floats = 256 MiB each
  Tensor a = Tensor::empty(Shape{n}), b = Tensor::empty(Shape{n});
  const float* src = a.data();
  float* dst = b.data();
#pragma omp parallel for num_threads(threads) schedule(static)
  for (int64_t i = 0; i < n; i += 16384) {  // first touch by the threads that copy
    std::memset(a.data() + i, 0, std::min<int64_t>(16384, n - i) * 4);
    std::memset(dst + i, 0, std::min<int64_t>(16384, n - i) * 4);
  }
  double best = 0.0;
  for (int rep = 0; rep < 4; ++rep) {
    const auto t0 = std::chrono::steady_clock::now();
    const double c0 = thread_cpu_seconds();
#pragma omp parallel for num_threads(threads) schedule(static)
    for (int64_t i = 0; i < n; i += 16384) std::memcpy(dst + i, src + i, std::min<int64_t>(16384, n - i) * 4);
    const double s = cpu_clock ? thread_cpu_seconds() - c0 : seconds_since(t0);
    best = std::max(best, 2.0 * n * 4 / s * 1e-9);
  }
  return best;
}

double measure_core_round_trip_ns() {
  constexpr int kTrips = 1000, kBatches = 20;  // ~6 ms at 300 ns a trip
  constexpr double kBudget = 0.2;               // seconds, for a loaded machine
  alignas(64) std::atomic<long> ball{0};  // odd: thread 0 served trip (ball + 1) / 2; even: thread 1 answered
  alignas(64) std::atomic<bool> stop{false};
  double best = NAN;
  const auto t0 = std::chrono::steady_clock::now();
  // The two threads go to two different CPUs of the caller's for the probe (else, on a loaded
  // machine, both may spin on one), and back to their own CPU sets after it.
  cpu_set_t allowed;
  CPU_ZERO(&allowed);
  sched_getaffinity(0, sizeof allowed, &allowed);
  int cpus[2] = {-1, -1};
  for (int c = 0, k = 0; c < CPU_SETSIZE && k < 2; ++c)
    if (CPU_ISSET(c, &allowed)) cpus[k++] = c;
  if (cpus[1] < 0) return NAN;
#pragma omp parallel num_threads(2)
  {
    cpu_set_t own, one;
    pthread_getaffinity_np(pthread_self(), sizeof own, &own);
    CPU_ZERO(&one);
    CPU_SET(cpus[omp_get_thread_num()], &one);
    pthread_setaffinity_np(pthread_self(), sizeof one, &one);
    if (omp_get_thread_num() == 1) {
      for (long i = 0; !stop.load(std::memory_order_relaxed);)
        if (ball.load(std::memory_order_acquire) == 2 * i + 1) ball.store(2 * ++i, std::memory_order_release);
    } else {
      for (long i = 0, batches = 0; batches < kBatches && seconds_since(t0) < kBudget;) {
        const auto b0 = std::chrono::steady_clock::now();
        bool done = true;
        for (int k = 0; k < kTrips && done; ++k, ++i) {
          ball.store(2 * i + 1, std::memory_order_release);
          for (unsigned spin = 1; ball.load(std::memory_order_acquire) != 2 * i + 2; ++spin)
            if (spin % 4096 == 0 && seconds_since(t0) > kBudget) {  // the partner is not running
              done = false;
              break;
            }
        }
        const double ns = std::chrono::duration<double, std::nano>(std::chrono::steady_clock::now() - b0).count() / kTrips;
        if (done) {
          best = std::isnan(best) ? ns : std::min(best, ns);
          ++batches;
        }
      }
      stop.store(true, std::memory_order_relaxed);
    }
    pthread_setaffinity_np(pthread_self(), sizeof own, &own);
  }
  return best;
}

}  // namespace genudc
