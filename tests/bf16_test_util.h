// Helpers of the bf16 kernel tests: bf16-rounded and double copies of operands, the per-element bf16
// accuracy bound, and the skip where the CPU has no AVX512-BF16.
#pragma once
#include <catch2/catch.hpp>

#include <cmath>
#include <vector>

#include "compare.h"
#include "tensor/kernels/bf16.h"

namespace genudc::testing {

inline std::vector<double> rounded(const std::vector<float>& v) {
  std::vector<double> r(v.size());
  for (size_t i = 0; i < v.size(); ++i) r[i] = bf16_round(v[i]);
  return r;
}
inline std::vector<double> as_double(const std::vector<float>& v) { return std::vector<double>(v.begin(), v.end()); }
inline std::vector<double> magnitudes(const std::vector<float>& v) {
  std::vector<double> r(v.size());
  for (size_t i = 0; i < v.size(); ++i) r[i] = std::abs(double(v[i]));
  return r;
}

// |got - want| <= sum_abs * 2u (+ fp32 noise on what the output held before) for every element:
// u = 2^-8 is the bf16 unit roundoff; each operand rounds by at most u relative, a product by at most
// 2u + u^2 (the u^2 and the fp32 sums are in the slack).
inline void check_bf16_bound(const std::vector<float>& got, const std::vector<double>& want,
                             const std::vector<double>& sum_abs, const std::vector<float>& before) {
  Worst w;
  for (size_t i = 0; i < got.size(); ++i) {
    const double bound = sum_abs[i] * 2 * std::ldexp(1.0, -8) * 1.01 + 1e-6 * (1.0 + std::abs(double(before[i])));
    const double r = std::isfinite(got[i]) ? std::abs(got[i] - want[i]) / bound : INFINITY;
    if (!(r <= w.ratio)) w = {r, i, double(got[i]), want[i]};
  }
  INFO("bf16 accuracy bound: " << w.str());
  CHECK(w.ok());
}

inline bool bf16_here() {
  if (has_avx512_bf16()) return true;
  WARN("no AVX512-BF16 on this CPU (or GENUDC_ISA=avx2): the bf16 kernels are not run");
  return false;
}

}  // namespace genudc::testing
