// attention3d: scaled dot-product attention over the D*H*W tokens of (N, C, D, H, W) tensors, on top
// of tensor/kernels/attention.h. q, k, v are channel-major already: (N, C, T) = (N*heads, C/heads, T),
// so heads need no permute. Saves the output and the per-row log-sum-exp (B, T) for backward. In the
// operand precision of compute_precision() (tensor/precision.h).
#include <cmath>
#include <cstring>
#include <stdexcept>

#include "../autograd.h"
#include "../kernels/attention.h"
#include "../ops.h"
#include "../profiler.h"

namespace genudc {

namespace {
// A zero-filled tensor by memset (Tensor::zeros fills element by element; this runs every backward).
Tensor zeroed(const Shape& shape) {
  Tensor t = Tensor::empty(shape);
  std::memset(t.data(), 0, sizeof(float) * size_t(t.numel()));
  return t;
}
}  // namespace

Tensor attention3d(const Tensor& q, const Tensor& k, const Tensor& v, int heads) {
  const profiler::OpScope prof("attention3d");
  if (q.dim() != 5) throw std::invalid_argument("attention3d: expects (N, C, D, H, W), got " + q.shape().str());
  check_same_shape("attention3d (q, k)", q.shape(), k.shape());
  check_same_shape("attention3d (q, v)", q.shape(), v.shape());
  const int64_t N = q.size(0), C = q.size(1), T = q.numel() / (N * C);
  if (heads <= 0 || C % heads != 0)
    throw std::invalid_argument("attention3d: " + std::to_string(C) + " channels not divisible into " +
                                std::to_string(heads) + " heads");
  const int Dh = int(C / heads);
  const AttentionShape s{int(N * heads), Dh, int(T), float(1.0 / std::sqrt(double(Dh)))};
  const Tensor qc = q.contiguous().detach(), kc = k.contiguous().detach(), vc = v.contiguous().detach();
  Tensor o = Tensor::empty(q.shape());
  Tensor lse = Tensor::empty({int64_t(s.B), T});
  const Precision prec = compute_precision();  // the backward runs in the forward's precision
  attention_fwd(s, qc.data(), kc.data(), vc.data(), o.data(), lse.data(), prec);
  profiler::add_flops(s.flops_fwd());
  if (needs_grad({&q, &k, &v})) {
    const Tensor os = o.detach();
    record(o, "attention3d", {q, k, v},
           [q = GradRef(q), k = GradRef(k), v = GradRef(v), qc, kc, vc, os, lse, s, prec](const Tensor& g) {
      const Tensor go = g.contiguous();
      // the kernel produces all three in one pass; unwanted ones go to scratch buffers
      Tensor gq = zeroed(q.shape()), gk = zeroed(q.shape()), gv = zeroed(q.shape());
      attention_bwd(s, qc.data(), kc.data(), vc.data(), os.data(), lse.data(), go.data(), gq.data(), gk.data(),
                    gv.data(), prec);
      profiler::add_flops(2.5 * s.flops_fwd());  // S = QK^T again, dV, dP, dQ, dK: 5 products of 2 B T^2 Dh
      if (q.requires_grad()) accumulate_grad(q, gq);
      if (k.requires_grad()) accumulate_grad(k, gk);
      if (v.requires_grad()) accumulate_grad(v, gv);
    });
  }
  return o;
}

}  // namespace genudc
