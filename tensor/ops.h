// genudc primitive ops: the tape-recording public API. Forward and backward of each family live side
// by side in tensor/ops/<family>.cpp; the heavy kernels (conv3d, gemm, attention, group_norm) are in
// tensor/kernels/ with a scalar reference twin each.
//
// Conventions
// - Layout NCDHW, float32. Inputs may be strided views: ops call contiguous() where a kernel needs it.
// - Binary element-wise ops broadcast numpy-style (shapes aligned at the right; an extent of 1, or a
//   missing leading dim, broadcasts). E.g. x (N, C, D, H, W) + bias (1, C, 1, 1, 1) or temb (N, C, 1, 1, 1).
// - Shape errors throw std::invalid_argument naming the op and both shapes.
// - Every op records a backward node when gradient recording is on and an input requires grad.
#pragma once
#include <vector>

#include "tensor.h"

namespace genudc {

// ---------------------------------------------------------------- element-wise (ops/elementwise.cpp)
Tensor add(const Tensor& a, const Tensor& b);
Tensor sub(const Tensor& a, const Tensor& b);
Tensor mul(const Tensor& a, const Tensor& b);
Tensor div(const Tensor& a, const Tensor& b);
Tensor scale(const Tensor& a, float s);       // a * s
Tensor add_scalar(const Tensor& a, float s);  // a + s
Tensor neg(const Tensor& a);
Tensor exp(const Tensor& a);
Tensor log(const Tensor& a);
Tensor sqrt(const Tensor& a);
Tensor sigmoid(const Tensor& a);
Tensor tanh(const Tensor& a);
Tensor silu(const Tensor& a);                      // a * sigmoid(a)
Tensor clamp(const Tensor& a, float lo, float hi);  // gradient 0 outside [lo, hi]

inline Tensor operator+(const Tensor& a, const Tensor& b) { return add(a, b); }
inline Tensor operator-(const Tensor& a, const Tensor& b) { return sub(a, b); }
inline Tensor operator*(const Tensor& a, const Tensor& b) { return mul(a, b); }
inline Tensor operator/(const Tensor& a, const Tensor& b) { return div(a, b); }
inline Tensor operator*(const Tensor& a, float s) { return scale(a, s); }
inline Tensor operator*(float s, const Tensor& a) { return scale(a, s); }
inline Tensor operator+(const Tensor& a, float s) { return add_scalar(a, s); }
inline Tensor operator-(const Tensor& a) { return neg(a); }

// ---------------------------------------------------------------- reductions (ops/reduce.cpp)
Tensor sum(const Tensor& a);  // all elements -> shape ()
Tensor mean(const Tensor& a);
Tensor sum(const Tensor& a, const std::vector<int>& dims, bool keepdim = false);
Tensor mean(const Tensor& a, const std::vector<int>& dims, bool keepdim = false);
// Sums `g` down to `shape` over broadcast dims (the backward of broadcasting). No autograd.
Tensor reduce_to_shape(const Tensor& g, const Shape& shape);

// ---------------------------------------------------------------- shape (ops/shape.cpp)
Tensor reshape(const Tensor& a, const std::vector<int64_t>& shape);  // one extent may be -1; view if contiguous
Tensor permute(const Tensor& a, const std::vector<int>& order);      // view
Tensor slice(const Tensor& a, int dim, int64_t start, int64_t end);  // [start, end) along dim; view
Tensor concat(const std::vector<Tensor>& parts, int dim);            // U-Net skips: dim = 1
// pads[2*i], pads[2*i+1]: elements added before / after along dim i (rank entries pairs, >= 0).
Tensor pad(const Tensor& a, const std::vector<int64_t>& pads, float value = 0.0f);

// ---------------------------------------------------------------- matmul (ops/matmul.cpp)
// a (..., M, K) @ b (..., K, N) -> (..., M, N). Batch dims must match, or b is 2-D (shared).
Tensor matmul(const Tensor& a, const Tensor& b);
// x (..., IN), weight (OUT, IN), bias (OUT) or undefined -> (..., OUT)
Tensor linear(const Tensor& x, const Tensor& weight, const Tensor& bias);

// ---------------------------------------------------------------- conv3d (ops/conv3d.cpp)
// x (N, Cin, D, H, W), weight (Cout, Cin, K, K, K) with K in {1, 3}, bias (Cout) or undefined,
// stride 1 or 2, padding 0 or 1 -> (N, Cout, OD, OH, OW), OD = (D + 2p - K) / s + 1.
Tensor conv3d(const Tensor& x, const Tensor& weight, const Tensor& bias, int stride = 1, int padding = 0);

// ---------------------------------------------------------------- resampling (ops/resample.cpp)
Tensor upsample_nearest2x(const Tensor& x);  // (N, C, D, H, W) -> (N, C, 2D, 2H, 2W)
Tensor avg_pool2x(const Tensor& x);          // (N, C, D, H, W) -> (N, C, D/2, H/2, W/2); even extents

// ---------------------------------------------------------------- normalisation (ops/norm.cpp)
// x (N, C, ...), C % groups == 0, gamma and beta (C) (either may be undefined: 1 and 0).
Tensor group_norm(const Tensor& x, int groups, const Tensor& gamma, const Tensor& beta, float eps = 1e-5f);
// silu(group_norm(x)) in one pass forward and backward (the ResBlock pattern).
Tensor group_norm_silu(const Tensor& x, int groups, const Tensor& gamma, const Tensor& beta, float eps = 1e-5f);
Tensor softmax(const Tensor& x);  // over the last dim (ops/softmax.cpp)

// ---------------------------------------------------------------- recomputed conv inputs (ops/conv_recompute.cpp)
// conv3d(silu(group_norm(x))) (silu) or conv3d(group_norm(x)), and conv3d(upsample_nearest2x(x)), as one op
// that does not keep the conv's input: its backward recomputes it from x (and the statistics). The
// ResBlock, attention-input and Upsample patterns, one activation less each on the tape. Same values
// and gradients, bit for bit, as the two ops.
struct NormConvOptions {
  int groups = 1;
  float eps = 1e-5f;
  bool silu = true;
  int stride = 1, padding = 0;  // of the conv
};
Tensor group_norm_conv3d(const Tensor& x, const Tensor& gamma, const Tensor& beta, const Tensor& weight,
                         const Tensor& bias, const NormConvOptions& o);
// res + group_norm_conv3d(x, ...) (res: the conv's output shape) as one op: the same values and gradients as
// add(res, group_norm_conv3d(...)), the residual added as the Winograd kernels store (no pass of its own).
Tensor group_norm_conv3d_add(const Tensor& x, const Tensor& gamma, const Tensor& beta, const Tensor& weight,
                             const Tensor& bias, const NormConvOptions& o, const Tensor& res);
Tensor upsample_conv3d(const Tensor& x, const Tensor& weight, const Tensor& bias, int stride = 1, int padding = 0);

// ---------------------------------------------------------------- attention (ops/attention.cpp)
// q, k, v (N, C, D, H, W): scaled dot-product attention over the T = D*H*W tokens, `heads` heads of
// C/heads channels each (channels [h*C/heads, (h+1)*C/heads) form head h), scale 1/sqrt(C/heads).
// Returns (N, C, D, H, W). Never materialises T x T (online softmax).
Tensor attention3d(const Tensor& q, const Tensor& k, const Tensor& v, int heads = 1);

// ---------------------------------------------------------------- losses (ops/loss.cpp)
enum class Reduction { mean, sum };
Tensor mse_loss(const Tensor& pred, const Tensor& target, Reduction r = Reduction::mean);
Tensor l1_loss(const Tensor& pred, const Tensor& target, Reduction r = Reduction::mean);
// KL(N(mu, exp(logvar)) || N(0, 1)) = 0.5 * (mu^2 + exp(logvar) - 1 - logvar), per element, reduced.
Tensor kl_normal(const Tensor& mu, const Tensor& logvar, Reduction r = Reduction::mean);

}  // namespace genudc
