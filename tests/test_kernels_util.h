// Helpers shared by the kernel tests: random buffers, a double-precision central-difference gradient
// of a random projection <f(x), R>, the ISAs to cover; comparisons in compare.h.
#pragma once
#include <catch2/catch.hpp>

#include <cmath>
#include <cstdint>
#include <functional>
#include <limits>
#include <string>
#include <vector>

#include "tensor/cpu.h"
#include "tensor/kernels/conv3d.h"
#include "compare.h"
#include "tensor/rng.h"

namespace genudc::testing {

template <class T>
std::vector<T> random_vec(size_t n, Rng& rng, double lo = -1.0, double hi = 1.0) {
  std::vector<T> v(n);
  for (auto& e : v) e = T(lo + (hi - lo) * rng.uniform_double());
  return v;
}

// The ISAs whose kernels run on this machine (AVX2 always; AVX-512 where the CPU has it).
inline std::vector<Isa> isas_here() {
  std::vector<Isa> v = {Isa::avx2};
  if (best_isa() == Isa::avx512) v.push_back(Isa::avx512);
  return v;
}

inline std::vector<float> to_float(const std::vector<double>& v) { return std::vector<float>(v.begin(), v.end()); }

// d<f(x), R>/dx by central differences (double, compare.h), for every element of x (keep x small).
inline std::vector<double> numeric_grad(std::vector<double>& x, const std::vector<double>& R,
                                        const std::function<std::vector<double>()>& f, double eps = 1e-6) {
  std::vector<double> g(x.size());
  for (size_t i = 0; i < x.size(); ++i) g[i] = central_difference(x[i], eps, R, f);
  return g;
}

// A conv shape for INFO lines: n2_ic16oc20_d5h7w9_k3s1p1.
inline std::string shape_name(const Conv3dShape& s) {
  return "n" + std::to_string(s.N) + "_ic" + std::to_string(s.Cin) + "oc" + std::to_string(s.Cout) + "_d" +
         std::to_string(s.D) + "h" + std::to_string(s.H) + "w" + std::to_string(s.W) + "_k" + std::to_string(s.K) +
         "s" + std::to_string(s.stride) + "p" + std::to_string(s.pad);
}

}  // namespace genudc::testing
