// THE closeness rule of the tests, one for every comparison of computed against expected values:
//   element i passes when |got_i - want_i| <= atol + rtol * |want_i| + stol * max(scale_floor, max_j |want_j|)
// (a non-finite got_i fails). The tolerance names its parts so each test says which it means:
//   atol / rtol     per element (numpy's allclose): kernels against references, finite differences;
//   stol + floor    relative to the largest expected value, so small entries of a large tensor (sums
//                   that cancel to float noise) do not dominate: float ops against double
//                   references or PyTorch fixtures.
// worst_error() reports the worst element (largest error / bound) with its index; ratio <= 1 passes.
#pragma once
#include <catch2/catch.hpp>

#include <cmath>
#include <cstddef>
#include <limits>
#include <string>
#include <vector>

namespace genudc::testing {

// The one central difference of every gradient test: d<f(x), R>/dx_k ~ <f(x + h e_k) - f(x - h e_k), R> / 2h,
// where xk is the element x_k that f reads. The difference is taken before the projection, so outputs
// the element does not touch cancel exactly. xk is restored.
template <class F>
double central_difference(double& xk, double h, const std::vector<double>& R, F&& f) {
  const double x0 = xk;
  xk = x0 + h;
  const std::vector<double> up = f();
  xk = x0 - h;
  const std::vector<double> down = f();
  xk = x0;
  double num = 0;
  for (size_t j = 0; j < R.size(); ++j) num += (up[j] - down[j]) * R[j];
  return num / (2 * h);
}

struct Tolerance {
  double atol = 0, rtol = 0;         // per element
  double stol = 0, scale_floor = 0;  // times max(scale_floor, max |want|)
};

struct Worst {
  double ratio = 0.0;  // error / bound of the worst element; <= 1 passes
  size_t index = 0;
  double got = 0.0, want = 0.0;
  bool ok() const { return ratio <= 1.0; }
  std::string str() const {
    return "worst element " + std::to_string(index) + ": got " + std::to_string(got) + " want " +
           std::to_string(want) + " (error / bound " + std::to_string(ratio) + ")";
  }
};

// error / bound of one element, with scale = max(scale_floor, max |want|) of its tensor.
inline double error_ratio(double got, double want, const Tolerance& t, double scale = 0.0) {
  if (!std::isfinite(got)) return std::numeric_limits<double>::infinity();
  const double err = std::abs(got - want), bound = t.atol + t.rtol * std::abs(want) + t.stol * scale;
  if (bound > 0) return err / bound;
  return err == 0 ? 0.0 : std::numeric_limits<double>::infinity();
}

template <class A, class B>
Worst worst_error(const std::vector<A>& got, const std::vector<B>& want, const Tolerance& t) {
  REQUIRE(got.size() == want.size());
  double scale = t.scale_floor;
  for (const B& w : want) scale = std::max(scale, std::abs(double(w)));
  Worst w;
  for (size_t i = 0; i < got.size(); ++i) {
    const double r = error_ratio(double(got[i]), double(want[i]), t, scale);
    if (!std::isnan(w.ratio) && !(r <= w.ratio)) w = {r, i, double(got[i]), double(want[i])};  // a NaN sticks
  }
  return w;
}

}  // namespace genudc::testing

// CHECKs that got and want are close under Tolerance{atol, rtol}, naming the worst element.
#define GENUDC_CHECK_CLOSE(got, want, atol, rtol)                                                      \
  do {                                                                                                \
    const auto worst_ = genudc::testing::worst_error(got, want, genudc::testing::Tolerance{atol, rtol}); \
    INFO(worst_.str());                                                                               \
    CHECK(worst_.ok());                                                                               \
  } while (0)
