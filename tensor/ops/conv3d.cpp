// conv3d on top of the kernels in tensor/kernels/conv3d.h (dispatched: bf16 / AVX-512 / AVX2 / reference),
// in the operand precision of compute_precision() (tensor/precision.h).
#include <stdexcept>

#include "../autograd.h"
#include "../kernels/conv3d.h"
#include "../ops.h"
#include "../profiler.h"

namespace genudc {

Tensor conv3d(const Tensor& x, const Tensor& weight, const Tensor& bias, int stride, int padding) {
  const profiler::OpScope prof("conv3d");
  if (x.dim() != 5 || weight.dim() != 5 || weight.size(1) != x.size(1))
    throw_shape_error("conv3d (x, weight)", x.shape(), weight.shape());
  const int K = int(weight.size(2));
  if ((K != 1 && K != 3) || weight.size(3) != K || weight.size(4) != K)
    throw std::invalid_argument("conv3d: kernel must be 1x1x1 or 3x3x3, weight " + weight.shape().str());
  if ((stride != 1 && stride != 2) || (padding != 0 && padding != 1))
    throw std::invalid_argument("conv3d: stride " + std::to_string(stride) + " padding " + std::to_string(padding) +
                                " (supported: stride 1 or 2, padding 0 or 1)");
  if (bias.defined()) check_same_shape("conv3d bias", bias.shape(), Shape{weight.size(0)});
  const Conv3dShape s{int(x.size(0)), int(x.size(1)), int(weight.size(0)), int(x.size(2)), int(x.size(3)),
                      int(x.size(4)), K, stride, padding};
  if (s.OD() <= 0 || s.OH() <= 0 || s.OW() <= 0)
    throw std::invalid_argument("conv3d: input " + x.shape().str() + " too small for kernel " + std::to_string(K));
  const Tensor xc = x.contiguous().detach(), wc = weight.contiguous().detach();
  const Tensor bc = bias.defined() ? bias.contiguous().detach() : Tensor();
  Tensor y = Tensor::empty({s.N, s.Cout, s.OD(), s.OH(), s.OW()});
  const Precision prec = compute_precision();  // the backward runs in the forward's precision
  conv3d_fwd(s, xc.data(), wc.data(), bc.defined() ? bc.data() : nullptr, y.data(), prec);
  profiler::add_flops(s.flops());
  if (needs_grad({&x, &weight, &bias}))
    record(y, "conv3d", {x, weight, bias}, [x, weight, bias, xc, wc, s, prec](const Tensor& g) {
      const Tensor gy = g.contiguous();
      if (x.requires_grad()) {
        Tensor gx = Tensor::zeros(x.shape());
        conv3d_bwd_data(s, gy.data(), wc.data(), gx.data(), prec);
        profiler::add_flops(s.flops());
        accumulate_grad(x, gx);
      }
      const bool want_w = weight.requires_grad(), want_b = bias.defined() && bias.requires_grad();
      if (want_w || want_b) {
        // the kernel computes both in one pass over gy; gw is needed as a buffer either way
        Tensor gw = Tensor::zeros(weight.shape());
        Tensor gb = want_b ? Tensor::zeros(bias.shape()) : Tensor();
        conv3d_bwd_weights(s, xc.data(), gy.data(), gw.data(), want_b ? gb.data() : nullptr, prec);
        profiler::add_flops(s.flops());
        if (want_w) accumulate_grad(weight, gw);
        if (want_b) accumulate_grad(bias, gb);
      }
    });
  return y;
}

}  // namespace genudc
