// conv3d on top of the kernels in tensor/kernels/conv3d.h (dispatched: bf16 / AVX-512 / AVX2 / reference),
// in the operand precision of compute_precision() (tensor/precision.h).
#include <stdexcept>

#include "../ops.h"
#include "../profiler.h"
#include "op_steps.h"

namespace genudc {

Conv3dShape conv3d_checked_shape(const Shape& x, const Tensor& weight, const Tensor& bias, int stride, int padding) {
  if (x.rank != 5 || weight.dim() != 5 || weight.size(1) != x[1])
    throw_shape_error("conv3d (x, weight)", x, weight.shape());
  const int K = int(weight.size(2));
  if ((K != 1 && K != 3) || weight.size(3) != K || weight.size(4) != K)
    throw std::invalid_argument("conv3d: kernel must be 1x1x1 or 3x3x3, weight " + weight.shape().str());
  if ((stride != 1 && stride != 2) || (padding != 0 && padding != 1))
    throw std::invalid_argument("conv3d: stride " + std::to_string(stride) + " padding " + std::to_string(padding) +
                                " (supported: stride 1 or 2, padding 0 or 1)");
  if (bias.defined()) check_same_shape("conv3d bias", bias.shape(), Shape{weight.size(0)});
  const Conv3dShape s{int(x[0]), int(x[1]), int(weight.size(0)), int(x[2]), int(x[3]), int(x[4]), K, stride, padding};
  if (s.OD() <= 0 || s.OH() <= 0 || s.OW() <= 0)
    throw std::invalid_argument("conv3d: input " + x.str() + " too small for kernel " + std::to_string(K));
  return s;
}

Tensor conv3d_forward(const Conv3dShape& s, const Tensor& x, const Tensor& w, const Tensor& b, Precision prec,
                      bool upsampled) {
  Tensor y = Tensor::empty({s.N, s.Cout, s.OD(), s.OH(), s.OW()});
  const float* bp = b.defined() ? b.data() : nullptr;
  if (!upsampled)
    conv3d_fwd(s, x.data(), w.data(), bp, y.data(), prec);
  else if (!conv3d_fwd_upsampled(s, x.data(), w.data(), bp, y.data(), prec))
    conv3d_fwd(s, upsample2x_forward(x).data(), w.data(), bp, y.data(), prec);  // upsampled tensor freed here
  profiler::add_flops(s.flops());
  return y;
}

Tensor conv3d_forward_add(const Conv3dShape& s, const Tensor& x, const Tensor& w, const Tensor& b, const Tensor& res,
                          Precision prec) {
  if (!res.defined()) return conv3d_forward(s, x, w, b, prec);
  check_same_shape("conv3d residual", res.shape(), Shape{s.N, s.Cout, s.OD(), s.OH(), s.OW()});
  const Tensor rc = res.contiguous().detach();
  Tensor y = Tensor::empty(rc.shape());
  if (conv3d_fwd_residual(s, x.data(), w.data(), b.defined() ? b.data() : nullptr, rc.data(), y.data(), prec)) {
    profiler::add_flops(s.flops());
    return y;
  }
  return add(rc, conv3d_forward(s, x, w, b, prec));  // nothing requires grad here: add records nothing
}

Tensor conv3d_backward_data(const Conv3dShape& s, const Tensor& w, const Tensor& gy, Precision prec) {
  Tensor gx = Tensor::empty({s.N, s.Cin, s.D, s.H, s.W});
  conv3d_bwd_data_overwrite(s, gy.data(), w.data(), gx.data(), prec);  // no zeroing pass
  profiler::add_flops(s.flops());
  return gx;
}

void conv3d_accumulate_data_grad(const Conv3dShape& s, const Tensor& w, const Tensor& gy, Precision prec,
                                 const GradRef& x) {
  if (!x.impl()->grad.defined() || !conv3d_bwd_data_adds_last(s, prec))
    return accumulate_grad(x, conv3d_backward_data(s, w, gy, prec));
  conv3d_bwd_data(s, gy.data(), w.data(), grad_accumulator(x).data(), prec);
  profiler::add_flops(s.flops());
}

void conv3d_backward_weights(const Conv3dShape& s, const Tensor& x, const Tensor& gy, Precision prec,
                             const GradRef& weight, const GradRef& bias, bool upsampled) {
  const bool want_w = weight.requires_grad(), want_b = bias.defined() && bias.requires_grad();
  if (want_w || want_b) {
    // the kernel computes both in one pass over gy; gw is needed as a buffer either way, overwritten
    // (the bits of zeros and +=, without the zeroing pass: 0.4-0.6 ms a call at 256 -> 256 4^3 N = 1, whose
    // gw is 7 MiB, in the paper-64 diffusion batch-1 step; docs/kernels.md "Session 17: the diffusion
    // step at batch 1")
    Tensor gw = Tensor::empty(weight.shape());
    Tensor gb = want_b ? Tensor::zeros(bias.shape()) : Tensor();
    float* gbp = want_b ? gb.data() : nullptr;
    if (!upsampled)
      conv3d_bwd_weights(s, x.data(), gy.data(), gw.data(), gbp, prec, true);
    else if (!conv3d_bwd_weights_upsampled(s, x.data(), gy.data(), gw.data(), gbp, prec, true))
      conv3d_bwd_weights(s, upsample2x_forward(x).data(), gy.data(), gw.data(), gbp, prec, true);
    profiler::add_flops(s.flops());
    if (want_w) accumulate_grad(weight, gw);
    if (want_b) accumulate_grad(bias, gb);
  }
}

namespace {
// Both gradients of a pointwise conv in one kernel pass where conv3d_bwd_pointwise_takes (x and w both
// wanted): the bits of conv3d_accumulate_data_grad and conv3d_backward_weights. False, touching nothing, elsewhere.
bool conv3d_backward_pointwise(const Conv3dShape& s, const Tensor& xc, const Tensor& w, const Tensor& gy, Precision prec,
                               const GradRef& x, const GradRef& weight, const GradRef& bias) {
  if (!x.requires_grad() || !weight.requires_grad() || !conv3d_bwd_pointwise_takes(s, prec)) return false;
  const bool into_grad = x.impl()->grad.defined() && conv3d_bwd_data_adds_last(s, prec);
  Tensor gx = into_grad ? grad_accumulator(x) : Tensor::empty({s.N, s.Cin, s.D, s.H, s.W});
  const bool want_b = bias.defined() && bias.requires_grad();
  Tensor gw = Tensor::empty(weight.shape()), gb = want_b ? Tensor::zeros(bias.shape()) : Tensor();
  conv3d_bwd_pointwise(s, xc.data(), gy.data(), w.data(), gx.data(), !into_grad, gw.data(), want_b ? gb.data() : nullptr,
                       prec);
  profiler::add_flops(2 * s.flops());
  if (!into_grad) accumulate_grad(x, gx);
  accumulate_grad(weight, gw);
  if (want_b) accumulate_grad(bias, gb);
  return true;
}
}  // namespace

Tensor conv3d(const Tensor& x, const Tensor& weight, const Tensor& bias, int stride, int padding) {
  const profiler::OpScope prof("conv3d");
  const Conv3dShape s = conv3d_checked_shape(x.shape(), weight, bias, stride, padding);
  const Tensor xc = x.contiguous().detach(), wc = weight.contiguous().detach();
  const Tensor bc = bias.defined() ? bias.contiguous().detach() : Tensor();
  const Precision prec = compute_precision();  // the backward runs in the forward's precision
  Tensor y = conv3d_forward(s, xc, wc, bc, prec);
  if (needs_grad({&x, &weight, &bias}))
    record(y, "conv3d", {x, weight, bias},
           [x = GradRef(x), weight = GradRef(weight), bias = GradRef(bias), xc, wc, s, prec](const Tensor& g) {
             const Tensor gy = g.contiguous();
             if (conv3d_backward_pointwise(s, xc, wc, gy, prec, x, weight, bias)) return;
             if (x.requires_grad()) conv3d_accumulate_data_grad(s, wc, gy, prec, x);
             conv3d_backward_weights(s, xc, gy, prec, weight, bias);
           });
  return y;
}

}  // namespace genudc
