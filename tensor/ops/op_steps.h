// The forward and backward steps of conv3d, group_norm and nearest upsampling, shared by their ops
// (conv3d.cpp, norm.cpp, resample.cpp) and by the fused ops of conv_recompute.cpp. Not part of the
// public API; no autograd here: the ops record, these compute.
#pragma once
#include "../autograd.h"
#include "../kernels/conv3d.h"
#include "../kernels/group_norm.h"
#include "../precision.h"

namespace genudc {

// conv3d's checks (ops.h) of an input of shape x: the kernel shape, or std::invalid_argument.
Conv3dShape conv3d_checked_shape(const Shape& x, const Tensor& weight, const Tensor& bias, int stride, int padding);
// y (N, Cout, OD, OH, OW) = conv3d(x, w, b) of contiguous operands (b may be undefined). upsampled:
// the conv's input is the nearest 2x upsampling of x (N, Cin, D / 2, H / 2, W / 2), which the fp32
// SIMD kernels read from x directly (conv3d_fwd_upsampled) and the others get written first.
Tensor conv3d_forward(const Conv3dShape& s, const Tensor& x, const Tensor& w, const Tensor& b, Precision prec,
                      bool upsampled = false);
// y = res + conv3d_forward(s, x, w, b, prec) (res undefined: conv3d_forward; else of y's shape): res added
// as the Winograd kernels store y (conv3d_fwd_residual), elsewhere by add's kernel after; the bits of add.
Tensor conv3d_forward_add(const Conv3dShape& s, const Tensor& x, const Tensor& w, const Tensor& b, const Tensor& res,
                          Precision prec);
// The backward of y = conv3d(x, weight, bias) for a contiguous gy, in two halves: from the forward
// input x (upsampled as conv3d_forward), accumulates into weight and bias (those that require grad);
// from the forward weight w, returns gx (x's shape).
void conv3d_backward_weights(const Conv3dShape& s, const Tensor& x, const Tensor& gy, Precision prec,
                             const GradRef& weight, const GradRef& bias, bool upsampled = false);
Tensor conv3d_backward_data(const Conv3dShape& s, const Tensor& w, const Tensor& gy, Precision prec);
// x.grad += gx: into x's gradient directly where it exists and conv3d_bwd_data_adds_last (the same bits),
// else through conv3d_backward_data and accumulate_grad.
void conv3d_accumulate_data_grad(const Conv3dShape& s, const Tensor& w, const Tensor& gy, Precision prec,
                                 const GradRef& x);

// group_norm's checks (ops.h), naming the op `name`: the kernel shape, or std::invalid_argument.
GroupNormShape group_norm_checked_shape(const char* name, const Tensor& x, int groups, const Tensor& gamma,
                                        const Tensor& beta, float eps, bool silu);
// y = group_norm(x) (silu(group_norm(x)) with s.silu) of contiguous operands (gamma, beta may be
// undefined); writes mean and rstd (N, G).
Tensor group_norm_forward(const GroupNormShape& s, const Tensor& x, const Tensor& gamma, const Tensor& beta,
                          Tensor& mean, Tensor& rstd);
// The same y again from the mean and rstd group_norm_forward wrote (its bits, without the statistics
// passes).
Tensor group_norm_apply_forward(const GroupNormShape& s, const Tensor& x, const Tensor& gamma, const Tensor& beta,
                                const Tensor& mean, const Tensor& rstd);
// The backward of y = group_norm(x, gamma, beta) for gy, from the contiguous forward operands (xc, gc,
// bc) and the statistics: accumulates into x, gamma and beta (those that require grad). With y not
// null, also sets *y to the forward's y (group_norm_apply_forward's bits) from the same pass over x.
// A contiguous gy nobody else holds (moved in) may become x's gradient, overwritten.
void group_norm_backward(const GroupNormShape& s, const Tensor& xc, const Tensor& gc, const Tensor& bc,
                         const Tensor& mean, const Tensor& rstd, Tensor gy, const GradRef& x,
                         const GradRef& gamma, const GradRef& beta, Tensor* y = nullptr);

// y (N, C, 2D, 2H, 2W) = nearest upsampling of a contiguous x (N, C, D, H, W).
Tensor upsample2x_forward(const Tensor& x);
// The backward of y = upsample2x(x): gx (x's shape) = the sums of gy over each 2x2x2 block.
Tensor upsample2x_backward(const Tensor& gy, const Shape& x);

}  // namespace genudc
