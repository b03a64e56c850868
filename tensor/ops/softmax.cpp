// Softmax over the last dim (attention's reference path, tests). Saves the output y: the backward is
// gx = y * (gy - <gy, y>) per row (softmax_ref.h).
#include <stdexcept>

#include "../autograd.h"
#include "../ops.h"
#include "../profiler.h"
#include "softmax_ref.h"

namespace genudc {

Tensor softmax(const Tensor& x) {
  const profiler::OpScope prof("softmax");
  if (x.dim() < 1 || x.size(-1) == 0) throw std::invalid_argument("softmax: needs a non-empty last dim, got " + x.shape().str());
  const Tensor xc = x.contiguous();
  const int64_t L = x.size(-1), R = x.numel() / L;
  Tensor y = Tensor::empty(x.shape());
  softmax_fwd_ref(R, L, xc.data(), y.data());
  profiler::add_float_traffic(2.0 * double(x.numel()));
  if (needs_grad({&x})) {
    const Tensor ys = y.detach();
    record(y, "softmax", {x}, [x = GradRef(x), ys, R, L](const Tensor& g) {
      const Tensor gy = g.contiguous();
      Tensor gx = Tensor::zeros(x.shape());
      softmax_bwd_ref(R, L, ys.data(), gy.data(), gx.data());
      profiler::add_float_traffic(3.0 * double(gx.numel()));
      accumulate_grad(x, gx);
    });
  }
  return y;
}

}  // namespace genudc
