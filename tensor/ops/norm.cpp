// GroupNorm (optionally fused with SiLU) over (N, C, ...).
// GroupNorm saves x (the input, alive anyway) and the per-(n, group) mean and rstd; it never keeps
// the normalised tensor.
#include <stdexcept>

#include "../autograd.h"
#include "../kernels/group_norm.h"
#include "../ops.h"
#include "../profiler.h"

namespace genudc {

static Tensor group_norm_impl(const char* name, const Tensor& x, int groups, const Tensor& gamma,
                              const Tensor& beta, float eps, bool fused_silu) {
  if (x.dim() < 2) throw std::invalid_argument(std::string(name) + ": expects (N, C, ...), got " + x.shape().str());
  const int64_t C = x.size(1);
  if (groups <= 0 || C % groups != 0)
    throw std::invalid_argument(std::string(name) + ": " + std::to_string(C) + " channels not divisible into " +
                                std::to_string(groups) + " groups");
  for (const Tensor* p : {&gamma, &beta})
    if (p->defined()) check_same_shape(std::string(name) + " affine", p->shape(), Shape{C});
  const profiler::OpScope prof(name);
  const Tensor xc = x.contiguous().detach();
  const Tensor gc = gamma.defined() ? gamma.contiguous().detach() : Tensor();
  const Tensor bc = beta.defined() ? beta.contiguous().detach() : Tensor();
  GroupNormShape s{int(x.size(0)), int(C), groups, x.numel() / (x.size(0) * C), eps, fused_silu};
  Tensor y = Tensor::empty(x.shape());
  Tensor mean = Tensor::empty({s.N, s.G}), rstd = Tensor::empty({s.N, s.G});
  group_norm_fwd(s, xc.data(), gc.defined() ? gc.data() : nullptr, bc.defined() ? bc.data() : nullptr, y.data(),
                 mean.data(), rstd.data());
  profiler::add_float_traffic(2.0 * double(x.numel()));  // x read, y written (the kernel reads x twice)
  if (needs_grad({&x, &gamma, &beta}))
    record(y, name, {x, gamma, beta}, [x, gamma, beta, xc, gc, bc, mean, rstd, s](const Tensor& g) {
      const Tensor gy = g.contiguous();
      const bool want_x = x.requires_grad();
      const bool want_g = gamma.defined() && gamma.requires_grad();
      const bool want_b = beta.defined() && beta.requires_grad();
      Tensor gx = want_x ? Tensor::zeros(x.shape()) : Tensor();
      Tensor ggamma = want_g ? Tensor::zeros(gamma.shape()) : Tensor();
      Tensor gbeta = want_b ? Tensor::zeros(beta.shape()) : Tensor();
      group_norm_bwd(s, xc.data(), gc.defined() ? gc.data() : nullptr, bc.defined() ? bc.data() : nullptr,
                     mean.data(), rstd.data(), gy.data(), want_x ? gx.data() : nullptr,
                     want_g ? ggamma.data() : nullptr, want_b ? gbeta.data() : nullptr);
      profiler::add_float_traffic(3.0 * double(x.numel()));  // x and gy read, gx written
      if (want_x) accumulate_grad(x, gx);
      if (want_g) accumulate_grad(gamma, ggamma);
      if (want_b) accumulate_grad(beta, gbeta);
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
