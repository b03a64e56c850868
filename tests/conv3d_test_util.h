// The conv3d tests' shared run: forward, backward-data and backward-weights of one shape through the
// dispatched entry points on a given thread count, outputs concatenated (y, gx, gw, gb); the Winograd
// backward-weights tests' case name and error unit.
#pragma once
#include <algorithm>
#include <cmath>
#include <string>
#include <vector>

#include "tensor/cpu.h"
#include "tensor/kernels/conv3d.h"

namespace genudc::testing {

inline std::vector<float> conv3d_all_outputs(const Conv3dShape& s, const std::vector<float>& x, const std::vector<float>& w,
                                             const std::vector<float>& gy, int threads, Precision prec) {
  const int saved = num_threads();
  set_num_threads(threads);
  std::vector<float> y(gy.size()), gx(x.size(), 0.f), gw(w.size(), 0.f), gb(s.Cout, 0.f);
  conv3d_fwd(s, x.data(), w.data(), nullptr, y.data(), prec);
  conv3d_bwd_data(s, gy.data(), w.data(), gx.data(), prec);
  conv3d_bwd_weights(s, x.data(), gy.data(), gw.data(), gb.data(), prec);
  set_num_threads(saved);
  y.insert(y.end(), gx.begin(), gx.end());
  y.insert(y.end(), gw.begin(), gw.end());
  y.insert(y.end(), gb.begin(), gb.end());
  return y;
}

// "n2 16->19 5x4x6" (the k3 s1 p1 shapes of the Winograd tests)
inline std::string wgrad_case_name(const Conv3dShape& s) {
  return "n" + std::to_string(s.N) + " " + std::to_string(s.Cin) + "->" + std::to_string(s.Cout) + " " +
         std::to_string(s.D) + "x" + std::to_string(s.H) + "x" + std::to_string(s.W);
}

// sqrt(N * D * H * W) * max|x| * max|gy|: the scale of a gw entry's rounding error in a Winograd
// backward-weights (its N * D * H * W summed products' errors grow like the square root of their count;
// the tests' bounds are multiples of it times the unit roundoff).
inline double wgrad_error_unit(const Conv3dShape& s, const std::vector<float>& x, const std::vector<float>& gy) {
  double mx = 0.0, mg = 0.0;
  for (float e : x) mx = std::max(mx, double(std::fabs(e)));
  for (float e : gy) mg = std::max(mg, double(std::fabs(e)));
  return std::sqrt(double(s.N) * s.D * s.H * s.W) * mx * mg;
}

}  // namespace genudc::testing
