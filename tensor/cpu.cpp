#include "cpu.h"

#include <omp.h>
#include <unistd.h>

#include <cstdlib>
#include <cstring>

namespace genudc {

Isa best_isa() {
  static const Isa isa = [] {
    const char* force = std::getenv("GENUDC_ISA");
    if (force && std::strcmp(force, "avx2") == 0) return Isa::avx2;
    __builtin_cpu_init();
    const bool avx512 = __builtin_cpu_supports("avx512f") && __builtin_cpu_supports("avx512dq") &&
                        __builtin_cpu_supports("avx512bw") && __builtin_cpu_supports("avx512vl");
    return avx512 ? Isa::avx512 : Isa::avx2;
  }();
  return isa;
}

const char* isa_name(Isa isa) { return isa == Isa::avx512 ? "avx512" : "avx2"; }

long l1d_cache_bytes() {
  static const long bytes = [] {
    const long b = sysconf(_SC_LEVEL1_DCACHE_SIZE);
    return b >= 4096 ? b : 32768L;
  }();
  return bytes;
}

void reexec_with_default_wait_policy(char** argv) {
  if (std::getenv("OMP_WAIT_POLICY") || std::getenv("GOMP_SPINCOUNT")) return;
  setenv("GOMP_SPINCOUNT", kDefaultSpinCount, 1);
  setenv("GENUDC_SPIN_DEFAULT", "1", 1);
  execv("/proc/self/exe", argv);
  unsetenv("GOMP_SPINCOUNT");  // exec failed: run on with libgomp's default, the environment as it was
  unsetenv("GENUDC_SPIN_DEFAULT");
}

bool wait_policy_is_genudc_default() {
  const char* mark = std::getenv("GENUDC_SPIN_DEFAULT");
  return mark && std::strcmp(mark, "1") == 0;
}

int num_threads() { return omp_get_max_threads(); }
void set_num_threads(int n) { omp_set_num_threads(n < 1 ? 1 : n > kMaxThreads ? kMaxThreads : n); }

SerialIfSmall::SerialIfSmall(double work) {
  if (work >= kSerialWork || omp_in_parallel()) return;
  saved_ = omp_get_max_threads();
  if (saved_ > 1)
    omp_set_num_threads(1);
  else
    saved_ = 0;
}
SerialIfSmall::~SerialIfSmall() {
  if (saved_) omp_set_num_threads(saved_);
}

std::string thread_count_problem(long long n) {
  if (n >= 1 && n <= kMaxThreads) return "";
  return "must be 1.." + std::to_string(kMaxThreads) + ", got " + std::to_string(n);
}

}  // namespace genudc
