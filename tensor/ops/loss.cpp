// Losses: mse, l1 and the KL divergence of N(mu, exp(logvar)) from N(0, 1). Each is one fused pass
// (no temporaries) with a deterministic chunked sum; backward is one pass from the saved inputs.
#include "../autograd.h"
#include "../ops.h"
#include "../profiler.h"
#include "internal.h"
#include "loss_ref.h"

namespace genudc {

template <LossKind k>
static Tensor loss_impl(const char* name, const Tensor& a, const Tensor& b, Reduction r) {
  const profiler::OpScope prof(name);
  check_same_shape(name, a.shape(), b.shape());
  const Tensor ac = a.contiguous().detach(), bc = b.contiguous().detach();
  const int64_t n = ac.numel();
  const double mult = r == Reduction::mean ? 1.0 / double(n) : 1.0;
  const float* xa = ac.data();
  const float* xb = bc.data();
  profiler::add_float_traffic(2.0 * double(n));
  const double total = chunked_sum(n, [xa, xb](int64_t i) { return double(loss_term<k>(xa[i], xb[i])); });
  Tensor y = Tensor::scalar(float(total * mult));
  if (needs_grad({&a, &b}))
    record(y, name, {a, b}, [a = GradRef(a), b = GradRef(b), ac, bc, n, mult](const Tensor& g) {
      const float gm = float(double(g.item()) * mult);
      Tensor ga = a.requires_grad() ? Tensor::empty(a.shape()) : Tensor();
      Tensor gb = b.requires_grad() ? Tensor::empty(b.shape()) : Tensor();
      float* pa = ga.defined() ? ga.data() : nullptr;
      float* pb = gb.defined() ? gb.data() : nullptr;
      const float* xa = ac.data();
      const float* xb = bc.data();
      profiler::add_float_traffic(double(n) * (2 + (pa ? 1 : 0) + (pb ? 1 : 0)));
#pragma omp parallel for simd schedule(static) if (parallel: n > kParallelGrain)
      for (int64_t i = 0; i < n; ++i) {
        float da, db;
        loss_term_grad<k>(xa[i], xb[i], da, db);
        if (pa) pa[i] = gm * da;
        if (pb) pb[i] = gm * db;
      }
      if (pa) accumulate_grad(a, ga);
      if (pb) accumulate_grad(b, gb);
    });
  return y;
}

Tensor mse_loss(const Tensor& pred, const Tensor& target, Reduction r) {
  return loss_impl<LossKind::mse>("mse_loss", pred, target, r);
}
Tensor l1_loss(const Tensor& pred, const Tensor& target, Reduction r) {
  return loss_impl<LossKind::l1>("l1_loss", pred, target, r);
}
Tensor kl_normal(const Tensor& mu, const Tensor& logvar, Reduction r) {
  return loss_impl<LossKind::kl_normal>("kl_normal", mu, logvar, r);
}

}  // namespace genudc
