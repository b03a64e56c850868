#include "ddpm.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

#include "tensor/autograd.h"

namespace genudc {

DdpmSchedule DdpmSchedule::linear(int T, double beta_start, double beta_end) {
  if (T < 2) throw std::invalid_argument("DDPM schedule: T must be >= 2, got " + std::to_string(T));
  if (!(beta_start > 0 && beta_start <= beta_end && beta_end < 1))
    throw std::invalid_argument("DDPM schedule: need 0 < beta_start <= beta_end < 1");
  DdpmSchedule s;
  s.T = T;
  s.beta.resize(T);
  s.alpha.resize(T);
  s.alpha_bar.resize(T);
  double prod = 1.0;
  for (int t = 0; t < T; ++t) {
    s.beta[t] = beta_start + (beta_end - beta_start) * t / (T - 1);
    s.alpha[t] = 1.0 - s.beta[t];
    prod *= s.alpha[t];
    s.alpha_bar[t] = prod;
  }
  return s;
}

namespace {

void check_t(const DdpmSchedule& s, const Tensor& x, const std::vector<int>& t) {
  if (x.dim() < 1 || int64_t(t.size()) != x.size(0))
    throw std::invalid_argument("DDPM: " + std::to_string(t.size()) + " timesteps for a batch of shape " +
                                x.shape().str());
  for (int ti : t)
    if (ti < 0 || ti >= s.T)
      throw std::invalid_argument("DDPM: timestep " + std::to_string(ti) + " outside [0, " + std::to_string(s.T) +
                                  ")");
}

// out[n] = a[n] * x[n] + b[n] * y[n], per batch element n (x, y contiguous, same shape).
Tensor axpby(const std::vector<double>& a, const Tensor& x, const std::vector<double>& b, const Tensor& y) {
  check_same_shape("DDPM combine", x.shape(), y.shape());
  Tensor xc = x.contiguous(), yc = y.contiguous();
  Tensor out = Tensor::empty(x.shape());
  const int64_t N = x.size(0), per = x.numel() / N;
  const float *px = xc.data(), *py = yc.data();
  float* po = out.data();
#pragma omp parallel for schedule(static)
  for (int64_t n = 0; n < N; ++n) {
    const float an = float(a[n]), bn = float(b[n]);
    for (int64_t i = n * per; i < (n + 1) * per; ++i) po[i] = an * px[i] + bn * py[i];
  }
  return out;
}

Tensor normal_like(const Shape& shape, Rng& rng) { return Tensor::normal(shape, 0.0f, 1.0f, rng); }

void clip_inplace(Tensor& x, float bound) {
  float* p = x.data();
  for (int64_t i = 0; i < x.numel(); ++i) p[i] = std::min(bound, std::max(-bound, p[i]));
}

Tensor eval_model(const EpsModel& model, const Tensor& x, int t, const Shape& shape) {
  NoGradGuard no_grad;
  Tensor eps = model(x, std::vector<int>(size_t(shape[0]), t));
  check_same_shape("DDPM sampler: model output", eps.shape(), shape);
  return eps.contiguous();
}

// x0 estimate from x_t and eps: (x_t - sqrt(1 - ab) eps) / sqrt(ab).
Tensor predict_x0(const Tensor& x, const Tensor& eps, double ab, int64_t N, bool clip, double bound) {
  std::vector<double> a(N, 1.0 / std::sqrt(ab)), b(N, -std::sqrt(1.0 - ab) / std::sqrt(ab));
  Tensor x0 = axpby(a, x, b, eps);
  if (clip) clip_inplace(x0, float(bound));
  return x0;
}

}  // namespace

Tensor q_sample(const DdpmSchedule& s, const Tensor& x0, const Tensor& eps, const std::vector<int>& t) {
  check_t(s, x0, t);
  std::vector<double> a(t.size()), b(t.size());
  for (size_t n = 0; n < t.size(); ++n) {
    a[n] = std::sqrt(s.alpha_bar[t[n]]);
    b[n] = std::sqrt(1.0 - s.alpha_bar[t[n]]);
  }
  return axpby(a, x0, b, eps);
}

NoisedBatch noise_batch(const DdpmSchedule& s, const Tensor& x0, Rng& rng) {
  NoisedBatch nb;
  nb.t.resize(size_t(x0.size(0)));
  for (int& ti : nb.t) ti = int(rng.below(uint64_t(s.T)));
  nb.eps = normal_like(x0.shape(), rng);
  nb.x_t = q_sample(s, x0, nb.eps, nb.t);
  return nb;
}

Tensor sample_ddpm(const DdpmSchedule& s, const EpsModel& model, const Shape& shape, Rng& rng,
                   const SamplerOptions& opt) {
  const int64_t N = shape[0];
  Tensor x = normal_like(shape, rng);
  for (int t = s.T - 1; t >= 0; --t) {
    Tensor eps = eval_model(model, x, t, shape);
    const double ab = s.alpha_bar[t], ab_prev = t > 0 ? s.alpha_bar[t - 1] : 1.0;
    // Posterior q(x_{t-1} | x_t, x0) = N(c0 x0 + ct x_t, beta~_t).
    Tensor x0 = predict_x0(x, eps, ab, N, opt.clip_x0, opt.clip_bound);
    if (opt.on_x0) opt.on_x0(t, x0);
    const double c0 = std::sqrt(ab_prev) * s.beta[t] / (1.0 - ab);
    const double ct = std::sqrt(s.alpha[t]) * (1.0 - ab_prev) / (1.0 - ab);
    x = axpby(std::vector<double>(N, c0), x0, std::vector<double>(N, ct), x);
    if (t > 0) {
      const double sigma = std::sqrt((1.0 - ab_prev) / (1.0 - ab) * s.beta[t]);
      x = axpby(std::vector<double>(N, 1.0), x, std::vector<double>(N, sigma), normal_like(shape, rng));
    }
    if (opt.progress) opt.progress->tick();
  }
  return x;
}

std::vector<int> ddim_timesteps(int T, int steps) {
  if (steps < 1 || steps > T)
    throw std::invalid_argument("DDIM: steps must be in [1, " + std::to_string(T) + "], got " + std::to_string(steps));
  std::vector<int> ts(static_cast<size_t>(steps));
  for (int i = 0; i < steps; ++i) ts[size_t(i)] = i * (T / steps);
  return ts;
}

Tensor sample_ddim(const DdpmSchedule& s, const EpsModel& model, const Shape& shape, int steps, Rng& rng,
                   const SamplerOptions& opt) {
  const int64_t N = shape[0];
  const std::vector<int> ts = ddim_timesteps(s.T, steps);
  Tensor x = normal_like(shape, rng);
  for (int i = steps - 1; i >= 0; --i) {
    const int t = ts[size_t(i)];
    Tensor eps = eval_model(model, x, t, shape);
    const double ab = s.alpha_bar[t], ab_prev = i > 0 ? s.alpha_bar[ts[size_t(i - 1)]] : 1.0;
    Tensor x0 = predict_x0(x, eps, ab, N, opt.clip_x0, opt.clip_bound);
    if (opt.on_x0) opt.on_x0(t, x0);
    if (opt.clip_x0) {  // keep eps consistent with the clipped x0
      std::vector<double> a(N, 1.0 / std::sqrt(1.0 - ab)), b(N, -std::sqrt(ab) / std::sqrt(1.0 - ab));
      eps = axpby(a, x, b, x0);
    }
    const double sigma = opt.eta * std::sqrt((1.0 - ab_prev) / (1.0 - ab) * (1.0 - ab / ab_prev));
    const double dir = std::sqrt(std::max(0.0, 1.0 - ab_prev - sigma * sigma));
    x = axpby(std::vector<double>(N, std::sqrt(ab_prev)), x0, std::vector<double>(N, dir), eps);
    if (sigma > 0)
      x = axpby(std::vector<double>(N, 1.0), x, std::vector<double>(N, sigma), normal_like(shape, rng));
    if (opt.progress) opt.progress->tick();
  }
  return x;
}

}  // namespace genudc
