// The conv3d tests' shared run: forward, backward-data and backward-weights of one shape through the
// dispatched entry points on a given thread count, outputs concatenated (y, gx, gw, gb).
#pragma once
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

}  // namespace genudc::testing
