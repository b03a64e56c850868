// The machine probes `genudc bench ops` prints in its header (tensor/kernels/fma_peak.h): the
// core-to-core round trip gives a time or NaN and leaves every thread's CPU set as it found it. No
// timing is asserted.
#include <omp.h>
#include <pthread.h>
#include <sched.h>  // CPU_COUNT

#include <catch2/catch.hpp>
#include <cmath>
#include <vector>

#include "tensor/kernels/fma_peak.h"

namespace {

// The number of CPUs each OpenMP thread of a 2-thread region may run on.
std::vector<int> thread_cpu_counts() {
  std::vector<int> counts(2, -1);
#pragma omp parallel num_threads(2)
  {
    cpu_set_t m;
    pthread_getaffinity_np(pthread_self(), sizeof m, &m);
    counts[omp_get_thread_num()] = CPU_COUNT(&m);
  }
  return counts;
}

}  // namespace

TEST_CASE("machine probes: the core round trip is a time or NaN, and every thread keeps its CPU set") {
  const std::vector<int> before = thread_cpu_counts();
  const double ns = genudc::measure_core_round_trip_ns();
  CHECK((std::isnan(ns) || (ns > 0 && ns < 1e6)));
  CHECK(thread_cpu_counts() == before);  // not restored, each probe thread would keep a single CPU
}
