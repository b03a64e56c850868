// GroupNorm (optionally fused with SiLU) over (N, C, ...).
// GroupNorm saves x (the input, alive anyway) and the per-(n, group) mean and rstd; it never keeps
// the normalised tensor.
#include <stdexcept>

#include "../ops.h"
#include "../profiler.h"
#include "op_steps.h"

namespace genudc {

GroupNormShape group_norm_checked_shape(const char* name, const Tensor& x, int groups, const Tensor& gamma,
                                        const Tensor& beta, float eps, bool silu) {
  if (x.dim() < 2) throw std::invalid_argument(std::string(name) + ": expects (N, C, ...), got " + x.shape().str());
  const int64_t C = x.size(1);
  if (groups <= 0 || C % groups != 0)
    throw std::invalid_argument(std::string(name) + ": " + std::to_string(C) + " channels not divisible into " +
                                std::to_string(groups) + " groups");
  for (const Tensor* p : {&gamma, &beta})
    if (p->defined()) check_same_shape(std::string(name) + " affine", p->shape(), Shape{C});
  return GroupNormShape{int(x.size(0)), int(C), groups, x.numel() / (x.size(0) * C), eps, silu};
}

Tensor group_norm_forward(const GroupNormShape& s, const Tensor& x, const Tensor& gamma, const Tensor& beta,
                          Tensor& mean, Tensor& rstd) {
  Tensor y = Tensor::empty(x.shape());
  mean = Tensor::empty({s.N, s.G}), rstd = Tensor::empty({s.N, s.G});
  group_norm_fwd(s, x.data(), gamma.defined() ? gamma.data() : nullptr, beta.defined() ? beta.data() : nullptr,
                 y.data(), mean.data(), rstd.data());
  profiler::add_float_traffic(2.0 * double(x.numel()));  // x read, y written (the kernel reads x twice)
  return y;
}

Tensor group_norm_apply_forward(const GroupNormShape& s, const Tensor& x, const Tensor& gamma, const Tensor& beta,
                                const Tensor& mean, const Tensor& rstd) {
  Tensor y = Tensor::empty(x.shape());
  group_norm_apply(s, x.data(), gamma.defined() ? gamma.data() : nullptr, beta.defined() ? beta.data() : nullptr,
                   mean.data(), rstd.data(), y.data());
  profiler::add_float_traffic(2.0 * double(x.numel()));  // x read, y written
  return y;
}

void group_norm_backward(const GroupNormShape& s, const Tensor& xc, const Tensor& gc, const Tensor& bc,
                         const Tensor& mean, const Tensor& rstd, Tensor gy, const GradRef& x,
                         const GradRef& gamma, const GradRef& beta, Tensor* y) {
  const bool want_x = x.requires_grad();
  const bool want_g = gamma.defined() && gamma.requires_grad();
  const bool want_b = beta.defined() && beta.requires_grad();
  // The kernel adds into x's gradient itself, or, while x has none, writes a new one (what adding into
  // zeros gives, without the zeroing: 0.7 ms a call at 64 ch 16^3 N = 16, 2.0 at 128 ch, on 2 threads;
  // docs/kernels.md "Session 14: time outside the kernels").
  const bool fresh = want_x && !x.impl()->grad.defined();
  // A new gradient goes over gy itself when nobody else sees gy (the fused norm-conv ops' d loss / d a,
  // moved in): each group's gy is read before its gx is written, and one tensor of x's size less is alive
  // (there, with the recomputed y as well).
  const bool over_gy = fresh && gy.impl_ptr().use_count() == 1 && gy.impl()->storage.use_count() == 1;
  Tensor gx = !want_x ? Tensor() : fresh ? (over_gy ? gy : Tensor::empty(x.shape())) : grad_accumulator(x);
  Tensor ggamma = want_g ? Tensor::zeros(gamma.shape()) : Tensor();
  Tensor gbeta = want_b ? Tensor::zeros(beta.shape()) : Tensor();
  if (y) *y = Tensor::empty(xc.shape());
  group_norm_bwd(s, xc.data(), gc.defined() ? gc.data() : nullptr, bc.defined() ? bc.data() : nullptr, mean.data(),
                 rstd.data(), gy.data(), want_x ? gx.data() : nullptr, want_g ? ggamma.data() : nullptr,
                 want_b ? gbeta.data() : nullptr, fresh, y ? y->data() : nullptr);
  profiler::add_float_traffic((y ? 4.0 : 3.0) * double(xc.numel()));  // x and gy read, gx (and y) written
  gy = Tensor();  // gx's only handle now, when it is gy's buffer
  if (fresh) accumulate_grad(x, gx);  // adopted: gx's only handle
  if (want_g) accumulate_grad(gamma, ggamma);
  if (want_b) accumulate_grad(beta, gbeta);
}

static Tensor group_norm_impl(const char* name, const Tensor& x, int groups, const Tensor& gamma,
                              const Tensor& beta, float eps, bool fused_silu) {
  const GroupNormShape s = group_norm_checked_shape(name, x, groups, gamma, beta, eps, fused_silu);
  const profiler::OpScope prof(name);
  const Tensor xc = x.contiguous().detach();
  const Tensor gc = gamma.defined() ? gamma.contiguous().detach() : Tensor();
  const Tensor bc = beta.defined() ? beta.contiguous().detach() : Tensor();
  Tensor mean, rstd;
  Tensor y = group_norm_forward(s, xc, gc, bc, mean, rstd);
  if (needs_grad({&x, &gamma, &beta}))
    record(y, name, {x, gamma, beta},
           [x = GradRef(x), gamma = GradRef(gamma), beta = GradRef(beta), xc, gc, bc, mean, rstd, s](const Tensor& g) {
             group_norm_backward(s, xc, gc, bc, mean, rstd, g.contiguous(), x, gamma, beta);
           });
  return y;
}

Tensor group_norm(const Tensor& x, int groups, const Tensor& gamma, const Tensor& beta, float eps) {
  return group_norm_impl("group_norm", x, groups, gamma, beta, eps, false);
}

Tensor group_norm_silu(const Tensor& x, int groups, const Tensor& gamma, const Tensor& beta, float eps) {
  return group_norm_impl("group_norm_silu", x, groups, gamma, beta, eps, true);
}

}  // namespace genudc
