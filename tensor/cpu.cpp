#include "cpu.h"

#include <omp.h>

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

int num_threads() { return omp_get_max_threads(); }
void set_num_threads(int n) { omp_set_num_threads(n < 1 ? 1 : n > kMaxThreads ? kMaxThreads : n); }

std::string thread_count_problem(long long n) {
  if (n >= 1 && n <= kMaxThreads) return "";
  return "must be 1.." + std::to_string(kMaxThreads) + ", got " + std::to_string(n);
}

}  // namespace genudc
