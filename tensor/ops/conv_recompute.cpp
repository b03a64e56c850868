// conv3d of a cheap prologue that the tape does not keep: conv3d(silu(group_norm(x))) (or without the
// SiLU) and conv3d(upsample_nearest2x(x)). With the two ops in turn, conv3d's node keeps its input a
// (the normalised or upsampled tensor) for the weight gradient; here the node keeps x instead (alive
// anyway: the block's input or its residual; for the upsampling 8x smaller than a) and the backward
// recomputes a with the same kernel (group norm: from the saved mean and rstd, inside its backward's
// first pass over x when x's or the affine's gradient is wanted, else its apply pass), uses it and
// frees it. One tensor of a's size less on the tape, for one more prologue forward in the backward;
// the values and gradients are the two ops', bit for bit (the same arithmetic). The fp32 SIMD conv kernels read the upsampling from x
// while they pack it (conv3d_fwd_upsampled), so there the upsampled a is never written at all.
#include <stdexcept>
#include <vector>

#include "../ops.h"
#include "../profiler.h"
#include "op_steps.h"

namespace genudc {

// res + conv3d(group_norm(x)) with res undefined: no residual. With one, the inputs start with res as
// add(res, conv) had them (the tape's order of nodes stays the same), and res gets gy last, after every
// read of gy: while res has no gradient it adopts gy's buffer (add's backward copied it for the conv).
static Tensor norm_conv(const char* name, const Tensor& x, const Tensor& gamma, const Tensor& beta,
                        const Tensor& weight, const Tensor& bias, const NormConvOptions& o, const Tensor& res) {
  const profiler::OpScope prof(name);
  const GroupNormShape ns = group_norm_checked_shape(name, x, o.groups, gamma, beta, o.eps, o.silu);
  const Conv3dShape cs = conv3d_checked_shape(x.shape(), weight, bias, o.stride, o.padding);
  const Tensor xc = x.contiguous().detach();
  const Tensor gc = gamma.defined() ? gamma.contiguous().detach() : Tensor();
  const Tensor bc = beta.defined() ? beta.contiguous().detach() : Tensor();
  const Tensor wc = weight.contiguous().detach();
  const Tensor cbc = bias.defined() ? bias.contiguous().detach() : Tensor();
  const Precision prec = compute_precision();  // the backward runs in the forward's precision
  Tensor mean, rstd;
  Tensor y = conv3d_forward_add(cs, group_norm_forward(ns, xc, gc, bc, mean, rstd), wc, cbc, res, prec);  // a freed here
  std::vector<Tensor> inputs = {x, gamma, beta, weight, bias};
  if (res.defined()) inputs.insert(inputs.begin(), res);
  if (needs_grad(inputs))
    record(y, name, inputs,
           [x = GradRef(x), gamma = GradRef(gamma), beta = GradRef(beta), weight = GradRef(weight),
            bias = GradRef(bias), res = res.defined() ? GradRef(res) : GradRef(), xc, gc, bc, wc, mean, rstd, ns, cs,
            prec](const Tensor& g) {
             const bool want_a = x.requires_grad() || (gamma.defined() && gamma.requires_grad()) ||
                                 (beta.defined() && beta.requires_grad());
             {
               const Tensor gy = g.contiguous();
               if (want_a) {
                 // d loss / d a first; group norm's backward then writes a again (the forward's bits, from
                 // the saved statistics) in its first pass over x, sharing the SiLU's exp: no pass over x
                 // of its own for the weight gradient's a, at one tensor of a's size more alive meanwhile
                 // (a with d loss / d a)
                 Tensor a;
                 group_norm_backward(ns, xc, gc, bc, mean, rstd, conv3d_backward_data(cs, wc, gy, prec), x, gamma,
                                     beta, &a);
                 conv3d_backward_weights(cs, a, gy, prec, weight, bias);
               } else {  // a again from the saved statistics alone
                 conv3d_backward_weights(cs, group_norm_apply_forward(ns, xc, gc, bc, mean, rstd), gy, prec, weight,
                                         bias);
               }
             }
             if (res.defined() && res.requires_grad()) accumulate_grad(res, g);
           });
  return y;
}

Tensor group_norm_conv3d(const Tensor& x, const Tensor& gamma, const Tensor& beta, const Tensor& weight,
                         const Tensor& bias, const NormConvOptions& o) {
  return norm_conv(o.silu ? "group_norm_silu_conv3d" : "group_norm_conv3d", x, gamma, beta, weight, bias, o, Tensor());
}

Tensor group_norm_conv3d_add(const Tensor& x, const Tensor& gamma, const Tensor& beta, const Tensor& weight,
                             const Tensor& bias, const NormConvOptions& o, const Tensor& res) {
  if (!res.defined()) throw std::invalid_argument("group_norm_conv3d_add: no residual");
  return norm_conv(o.silu ? "group_norm_silu_conv3d_add" : "group_norm_conv3d_add", x, gamma, beta, weight, bias, o,
                   res);
}

Tensor upsample_conv3d(const Tensor& x, const Tensor& weight, const Tensor& bias, int stride, int padding) {
  const profiler::OpScope prof("upsample_conv3d");
  if (x.dim() != 5) throw std::invalid_argument("upsample_conv3d: expects (N, C, D, H, W), got " + x.shape().str());
  const Shape& s = x.shape();
  const Conv3dShape cs = conv3d_checked_shape(Shape{s[0], s[1], 2 * s[2], 2 * s[3], 2 * s[4]}, weight, bias, stride,
                                              padding);
  const Tensor xc = x.contiguous().detach(), wc = weight.contiguous().detach();
  const Tensor bc = bias.defined() ? bias.contiguous().detach() : Tensor();
  const Precision prec = compute_precision();  // the backward runs in the forward's precision
  Tensor y = conv3d_forward(cs, xc, wc, bc, prec, true);  // upsampled while packed, or written and freed
  if (needs_grad({&x, &weight, &bias}))
    record(y, "upsample_conv3d", {x, weight, bias},
           [x = GradRef(x), weight = GradRef(weight), bias = GradRef(bias), xc, wc, cs, prec](const Tensor& g) {
             const Tensor gy = g.contiguous();
             conv3d_backward_weights(cs, xc, gy, prec, weight, bias, true);
             if (x.requires_grad())
               accumulate_grad(x, upsample2x_backward(conv3d_backward_data(cs, wc, gy, prec), x.shape()));
           });
  return y;
}

}  // namespace genudc
