// Batched matmul and linear on top of the GEMM kernel (tensor/kernels/gemm.h), in the operand
// precision of compute_precision() (tensor/precision.h). Backward:
// dA = dC @ B^T, dB = A^T @ dC (summed over the batch when B is shared), dbias = sum of dC rows.
#include <stdexcept>

#include "../autograd.h"
#include "../kernels/gemm.h"
#include "../ops.h"
#include "../profiler.h"

namespace genudc {

// a (..., M, K) @ b (..., K, N) or b (K, N).
Tensor matmul(const Tensor& a, const Tensor& b) {
  const profiler::OpScope prof("matmul");
  if (a.dim() < 2 || b.dim() < 2) throw_shape_error("matmul (needs rank >= 2)", a.shape(), b.shape());
  const int64_t M = a.size(-2), K = a.size(-1), N = b.size(-1);
  if (b.size(-2) != K) throw_shape_error("matmul", a.shape(), b.shape());
  const bool shared_b = b.dim() == 2;
  int64_t batch = 1;
  for (int d = 0; d < a.dim() - 2; ++d) batch *= a.size(d);
  if (!shared_b) {
    Shape ba = a.shape(), bb = b.shape();
    ba[a.dim() - 1] = ba[a.dim() - 2] = bb[b.dim() - 1] = bb[b.dim() - 2] = 0;
    if (ba != bb) throw_shape_error("matmul batch dims", a.shape(), b.shape());
  }
  const Tensor ac = a.contiguous().detach(), bc = b.contiguous().detach();
  const Precision prec = compute_precision();  // the backward runs in the forward's precision
  Shape out = a.shape();
  out[a.dim() - 1] = N;
  Tensor y = Tensor::empty(out);
  if (shared_b) {  // one GEMM: (batch*M, K) @ (K, N)
    gemm(false, false, batch * M, N, K, 1.0f, ac.data(), K, bc.data(), N, 0.0f, y.data(), N, prec);
  } else {
    for (int64_t i = 0; i < batch; ++i)
      gemm(false, false, M, N, K, 1.0f, ac.data() + i * M * K, K, bc.data() + i * K * N, N, 0.0f,
           y.data() + i * M * N, N, prec);
  }
  if (needs_grad({&a, &b}))
    record(y, "matmul", {a, b},
           [a = GradRef(a), b = GradRef(b), ac, bc, batch, M, K, N, shared_b, prec](const Tensor& g) {
      const Tensor gc = g.contiguous();
      if (a.requires_grad()) {  // dA (M, K) = dC (M, N) @ B^T
        Tensor ga = Tensor::empty(a.shape());
        if (shared_b)
          gemm(false, true, batch * M, K, N, 1.0f, gc.data(), N, bc.data(), N, 0.0f, ga.data(), K, prec);
        else
          for (int64_t i = 0; i < batch; ++i)
            gemm(false, true, M, K, N, 1.0f, gc.data() + i * M * N, N, bc.data() + i * K * N, N, 0.0f,
                 ga.data() + i * M * K, K, prec);
        accumulate_grad(a, ga);
      }
      if (b.requires_grad()) {  // dB (K, N) = A^T (K, M) @ dC (M, N)
        Tensor gb = Tensor::empty(b.shape());
        if (shared_b)
          gemm(true, false, K, N, batch * M, 1.0f, ac.data(), K, gc.data(), N, 0.0f, gb.data(), N, prec);
        else
          for (int64_t i = 0; i < batch; ++i)
            gemm(true, false, K, N, M, 1.0f, ac.data() + i * M * K, K, gc.data() + i * M * N, N, 0.0f,
                 gb.data() + i * K * N, N, prec);
        accumulate_grad(b, gb);
      }
    });
  return y;
}

// x (..., IN) viewed as (R, IN); y (R, OUT) = x @ W^T + bias.
Tensor linear(const Tensor& x, const Tensor& weight, const Tensor& bias) {
  const profiler::OpScope prof("linear");
  if (x.dim() < 1 || weight.dim() != 2 || x.size(-1) != weight.size(1))
    throw_shape_error("linear (x, weight)", x.shape(), weight.shape());
  const int64_t IN = weight.size(1), OUT = weight.size(0), R = x.numel() / IN;
  if (bias.defined()) check_same_shape("linear bias", bias.shape(), Shape{OUT});
  const Tensor xc = x.contiguous().detach(), wc = weight.contiguous().detach();
  const Precision prec = compute_precision();  // the backward runs in the forward's precision
  Shape out = x.shape();
  out[x.dim() - 1] = OUT;
  Tensor y = Tensor::empty(out);
  float* py = y.data();
  if (bias.defined()) {
    const Tensor bc = bias.contiguous();
    const float* pb = bc.data();
    for (int64_t r = 0; r < R; ++r)
      for (int64_t o = 0; o < OUT; ++o) py[r * OUT + o] = pb[o];
  }
  gemm(false, true, R, OUT, IN, 1.0f, xc.data(), IN, wc.data(), IN, bias.defined() ? 1.0f : 0.0f, py, OUT, prec);
  if (needs_grad({&x, &weight, &bias}))
    record(y, "linear", {x, weight, bias},
           [x = GradRef(x), weight = GradRef(weight), bias = GradRef(bias), xc, wc, R, IN, OUT, prec](const Tensor& g) {
      const Tensor gc = g.contiguous();
      if (x.requires_grad()) {  // dx (R, IN) = g (R, OUT) @ W (OUT, IN)
        Tensor gx = Tensor::empty(x.shape());
        gemm(false, false, R, IN, OUT, 1.0f, gc.data(), OUT, wc.data(), IN, 0.0f, gx.data(), IN, prec);
        accumulate_grad(x, gx);
      }
      if (weight.requires_grad()) {  // dW (OUT, IN) = g^T (OUT, R) @ x (R, IN)
        Tensor gw = Tensor::empty(weight.shape());
        gemm(true, false, OUT, IN, R, 1.0f, gc.data(), OUT, xc.data(), IN, 0.0f, gw.data(), IN, prec);
        accumulate_grad(weight, gw);
      }
      if (bias.defined() && bias.requires_grad())
        accumulate_grad(bias, reduce_to_shape(reshape(gc, {R, OUT}), Shape{OUT}));
    });
  return y;
}

}  // namespace genudc
