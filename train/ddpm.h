// DDPM (Ho et al. 2020) on latents: the linear beta schedule, forward noising, and two samplers.
//
// Timesteps are 0-based: t in [0, T). alpha_t = 1 - beta_t, alpha_bar_t = prod_{s <= t} alpha_s, and
//   q(x_t | x0) = N(sqrt(alpha_bar_t) x0, (1 - alpha_bar_t) I).
// The network predicts eps (the noise) from (x_t, t) and is trained with an L1 loss on eps (train/).
//
// Samplers (both start from x_{T-1} ~ N(0, I), draw all noise from the Rng passed in, and are
// deterministic: same seed + same model + same thread count => same bits):
// - sample_ddpm: ancestral sampling over all T steps with the posterior variance
//   beta~_t = (1 - alpha_bar_{t-1}) / (1 - alpha_bar_t) beta_t (the paper's sampler).
// - sample_ddim: DDIM (Song et al. 2021) over S evenly spaced steps t_i = i * floor(T / S), eta = 0
//   deterministic after the initial noise, eta = 1 matches DDPM's variance.
// Both optionally clip the x0 estimate to [-1, 1] (the latents are min-max normalised to that range).
// All coefficients are computed in double precision.
#pragma once
#include <functional>
#include <vector>

#include "tensor/progress.h"
#include "tensor/rng.h"
#include "tensor/tensor.h"

namespace genudc {

struct DdpmSchedule {
  int T = 0;
  std::vector<double> beta, alpha, alpha_bar;  // each of length T

  // beta_t = beta_start + (beta_end - beta_start) * t / (T - 1).
  static DdpmSchedule linear(int T = 1000, double beta_start = 1e-4, double beta_end = 0.02);
};

// x_t = sqrt(alpha_bar_t) x0 + sqrt(1 - alpha_bar_t) eps, with one t per batch element.
// x0, eps: (N, ...) of the same shape; t: N values in [0, T). No autograd (data, not parameters).
Tensor q_sample(const DdpmSchedule& s, const Tensor& x0, const Tensor& eps, const std::vector<int>& t);

// A training input: t ~ U{0, ..., T-1} per element, eps ~ N(0, I), x_t = q_sample(x0, eps, t).
struct NoisedBatch {
  Tensor x_t, eps;     // shape of x0
  std::vector<int> t;  // N
};
NoisedBatch noise_batch(const DdpmSchedule& s, const Tensor& x0, Rng& rng);

// The eps-prediction network as the samplers see it: (x_t (N, ...), t (N)) -> eps (N, ...).
// Called with gradient recording off.
using EpsModel = std::function<Tensor(const Tensor& x_t, const std::vector<int>& t)>;

struct SamplerOptions {
  bool clip_x0 = true;          // clip the x0 estimate to [-clip_bound, clip_bound]
  double clip_bound = 1.0;
  double eta = 0.0;             // DDIM only
  Progress* progress = nullptr;  // ticked once per network evaluation when set
  // Called after every network evaluation with the timestep and the x0 estimate (clipped when
  // clip_x0): what the sample would be if the sampler stopped here (genudc sample --trajectory).
  std::function<void(int t, const Tensor& x0)> on_x0;
};

// Ancestral DDPM over all T steps. shape: (N, C, D, H, W) of the samples.
Tensor sample_ddpm(const DdpmSchedule& s, const EpsModel& model, const Shape& shape, Rng& rng,
                   const SamplerOptions& opt = {});
// DDIM over `steps` (1 <= steps <= T) evenly spaced timesteps.
Tensor sample_ddim(const DdpmSchedule& s, const EpsModel& model, const Shape& shape, int steps, Rng& rng,
                   const SamplerOptions& opt = {});
// The timesteps DDIM visits, ascending: i * floor(T / steps), i = 0 .. steps - 1.
std::vector<int> ddim_timesteps(int T, int steps);

}  // namespace genudc
