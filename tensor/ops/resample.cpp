// Nearest upsampling x2 and average pooling x2 over the D, H, W dims of (N, C, D, H, W).
#include <stdexcept>

#include "../autograd.h"
#include "../ops.h"
#include "../profiler.h"
#include "resample_ref.h"

namespace genudc {

static void check_5d(const char* op, const Tensor& x) {
  if (x.dim() != 5) throw std::invalid_argument(std::string(op) + ": expects (N, C, D, H, W), got " + x.shape().str());
}

// x and its 8x larger counterpart, read once and written once
static void add_resample_traffic(const Tensor& x) { profiler::add_float_traffic(9.0 * double(x.numel())); }

Tensor upsample_nearest2x(const Tensor& x) {
  const profiler::OpScope prof("upsample_nearest2x");
  check_5d("upsample_nearest2x", x);
  const Tensor xc = x.contiguous();
  const Shape& s = xc.shape();
  const int64_t P = s[0] * s[1], D = s[2], H = s[3], W = s[4];
  Tensor y = Tensor::empty({s[0], s[1], 2 * D, 2 * H, 2 * W});
  upsample2x_fwd_ref(P, D, H, W, xc.data(), y.data());
  add_resample_traffic(x);
  if (needs_grad({&x}))
    record(y, "upsample_nearest2x", {x}, [x, P, D, H, W](const Tensor& g) {
      const Tensor gc = g.contiguous();
      Tensor gx = Tensor::zeros(x.shape());
      upsample2x_bwd_ref(P, D, H, W, gc.data(), gx.data());
      add_resample_traffic(x);
      accumulate_grad(x, gx);
    });
  return y;
}

Tensor avg_pool2x(const Tensor& x) {
  const profiler::OpScope prof("avg_pool2x");
  check_5d("avg_pool2x", x);
  const Tensor xc = x.contiguous();
  const Shape& s = xc.shape();
  const int64_t P = s[0] * s[1], D = s[2], H = s[3], W = s[4];
  if (D % 2 || H % 2 || W % 2) throw std::invalid_argument("avg_pool2x: odd spatial extent in " + s.str());
  Tensor y = Tensor::empty({s[0], s[1], D / 2, H / 2, W / 2});
  avgpool2x_fwd_ref(P, D, H, W, xc.data(), y.data());
  add_resample_traffic(y);
  if (needs_grad({&x}))
    record(y, "avg_pool2x", {x}, [x, P, D, H, W](const Tensor& g) {
      const Tensor gc = g.contiguous();
      Tensor gx = Tensor::zeros(x.shape());
      avgpool2x_bwd_ref(P, D, H, W, gc.data(), gx.data());
      add_resample_traffic(gc);
      accumulate_grad(x, gx);
    });
  return y;
}

}  // namespace genudc
