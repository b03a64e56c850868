// Shared by the Winograd forward / backward-data tests (test_kernels_winograd.cpp, fp32, and
// test_kernels_winograd_bf16.cpp): the edge sweep's shapes, random operands and their double references.
#pragma once
#include <algorithm>
#include <cmath>
#include <functional>
#include <string>
#include <vector>

#include "tensor/kernels/conv3d.h"
#include "test_kernels_util.h"

namespace genudc::testing {

struct WinogradCase {
  Conv3dShape s;
  bool bias;
};

// Extents 1, 2, 3, 5, 7, 9 along each axis (the others small and mixed), then channel tails, one to
// three batch items and several tile blocks, and rows of 16, 17 and 35 (the output goes out in runs of
// up to 8 tiles along x: one whole run, a run and a 1-position tail, two runs and a 3-position tail).
inline std::vector<WinogradCase> winograd_edge_cases() {
  std::vector<WinogradCase> v;
  for (int e : {1, 2, 3, 5, 7, 9}) {
    v.push_back({{1, 17, 20, e, 4, 3, 3, 1, 1}, true});
    v.push_back({{2, 16, 16, 3, e, 2, 3, 1, 1}, false});
    v.push_back({{1, 20, 33, 2, 5, e, 3, 1, 1}, e % 2 == 1});
  }
  for (const WinogradCase& c : {WinogradCase{{3, 5, 7, 4, 5, 6, 3, 1, 1}, true}, WinogradCase{{2, 33, 18, 6, 6, 6, 3, 1, 1}, false},
                                WinogradCase{{1, 48, 80, 8, 7, 10, 3, 1, 1}, true}, WinogradCase{{2, 70, 40, 9, 8, 8, 3, 1, 1}, true},
                                WinogradCase{{1, 1, 1, 5, 5, 5, 3, 1, 1}, true},
                                WinogradCase{{3, 40, 9, 5, 4, 7, 3, 1, 1}, true},  // winograd_fwd_takes' few outputs
                                WinogradCase{{1, 16, 40, 4, 2, 16, 3, 1, 1}, true}, WinogradCase{{1, 24, 17, 2, 5, 17, 3, 1, 1}, false},
                                WinogradCase{{2, 19, 24, 3, 3, 35, 3, 1, 1}, true}})
    v.push_back(c);
  return v;
}

inline std::string winograd_case_name(const WinogradCase& c) {
  const Conv3dShape& s = c.s;
  return "N " + std::to_string(s.N) + " Cin " + std::to_string(s.Cin) + " Cout " + std::to_string(s.Cout) + " D " +
         std::to_string(s.D) + " H " + std::to_string(s.H) + " W " + std::to_string(s.W) + (c.bias ? " bias" : "");
}

inline double max_abs(const std::vector<float>& v) {
  double m = 0;
  for (float e : v) m = std::max(m, double(std::fabs(e)));
  return m;
}

// max |got - want|, infinite where got is NaN
inline double max_error(const std::vector<float>& got, const std::vector<double>& want) {
  double err = 0;
  for (size_t i = 0; i < got.size(); ++i) {
    const double e = std::fabs(double(got[i]) - want[i]);
    err = std::isnan(e) ? INFINITY : std::max(err, e);
  }
  return err;
}

// x (N, Cin, D, H, W), w in [-0.5, 0.5], b, gy in [-2, 2], gx0 (what gx holds before the accumulating
// backward-data); y_ref = the forward (+ b when bias), gx_ref = gx0 + the backward-data, gx_new = the
// backward-data alone (the overwrite), all conv3d_*_ref<double> on the fp32 operands.
struct WinogradOperands {
  std::vector<float> x, w, b, gy, gx0;
  std::vector<double> y_ref, gx_ref, gx_new;
};
inline WinogradOperands winograd_operands(const WinogradCase& c, Rng& rng) {
  const Conv3dShape& s = c.s;
  const size_t nx = size_t(s.N) * s.Cin * s.D * s.H * s.W, ny = size_t(s.N) * s.Cout * s.D * s.H * s.W;
  WinogradOperands o;
  o.x = random_vec<float>(nx, rng), o.w = random_vec<float>(size_t(s.Cout) * s.Cin * 27, rng, -0.5, 0.5);
  o.b = random_vec<float>(s.Cout, rng), o.gy = random_vec<float>(ny, rng, -2.0, 2.0), o.gx0 = random_vec<float>(nx, rng);
  auto to_double = [](const std::vector<float>& v) { return std::vector<double>(v.begin(), v.end()); };
  const auto xd = to_double(o.x), wd = to_double(o.w), bd = to_double(o.b), gyd = to_double(o.gy);
  o.y_ref.assign(ny, 0.0), o.gx_ref = to_double(o.gx0), o.gx_new.assign(nx, 0.0);
  conv3d_fwd_ref<double>(s, xd.data(), wd.data(), c.bias ? bd.data() : nullptr, o.y_ref.data());
  conv3d_bwd_data_ref<double>(s, gyd.data(), wd.data(), o.gx_ref.data());
  conv3d_bwd_data_ref<double>(s, gyd.data(), wd.data(), o.gx_new.data());
  return o;
}

// The shapes of the thread-count tests: several tile blocks, odd extents, one block of channels.
inline std::vector<Conv3dShape> winograd_thread_shapes() {
  return {Conv3dShape{2, 24, 40, 6, 8, 10, 3, 1, 1}, Conv3dShape{3, 64, 64, 8, 8, 8, 3, 1, 1},
          Conv3dShape{1, 16, 16, 5, 7, 9, 3, 1, 1}, Conv3dShape{3, 32, 8, 6, 5, 7, 3, 1, 1}, Conv3dShape{1, 32, 32, 4, 6, 34, 3, 1, 1},
          Conv3dShape{1, 16, 24, 16, 32, 32, 3, 1, 1},  // 16 channels on 16384 positions: bf16 Winograd too
          Conv3dShape{2, 140, 240, 3, 4, 5, 3, 1, 1}};  // U past kBigU (winograd_fwd.cpp): T of 24 tiles on 1 thread, 12 on 2
}

// y (ny) then gx (nx, 0.5 before) concatenated, from fwd(y) and bwd_data(gx) run on `threads` threads.
inline std::vector<float> winograd_outputs_on(int threads, size_t ny, size_t nx, const std::function<bool(float*)>& fwd,
                                              const std::function<bool(float*)>& bwd_data) {
  const int saved = num_threads();
  set_num_threads(threads);
  std::vector<float> y(ny), gx(nx, 0.5f);
  const bool ran = fwd(y.data()) && bwd_data(gx.data());
  set_num_threads(saved);
  REQUIRE(ran);
  y.insert(y.end(), gx.begin(), gx.end());
  return y;
}

}  // namespace genudc::testing
