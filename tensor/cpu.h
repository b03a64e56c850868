// CPU features and threads. The binary's baseline is AVX2+FMA; AVX-512 kernels (in *_avx512.cpp
// translation units) run only where the CPU has AVX-512F/DQ/BW/VL. GENUDC_ISA=avx2 forces the AVX2
// path (for testing both on an AVX-512 machine).
#pragma once
#include <string>

namespace genudc {

enum class Isa { avx2, avx512 };
Isa best_isa();            // what the kernels use: runtime detection, capped by GENUDC_ISA
const char* isa_name(Isa isa);

int num_threads();          // OpenMP threads the kernels use (OMP_NUM_THREADS / set_num_threads)
void set_num_threads(int n);  // clamped to 1..kMaxThreads

// Upper bound of a thread count asked for (--threads): far above the cores of any machine this runs
// on, low enough that OpenMP can create the threads (each one reserves a stack; libgomp aborts or
// crashes when it cannot).
constexpr int kMaxThreads = 1024;
// "" if n is a usable thread count, else the problem ("must be 1..1024, got 5000").
std::string thread_count_problem(long long n);

}  // namespace genudc
