// DDPM schedule, forward-noising statistics, samplers (shape, determinism, and correctness on a
// Gaussian data distribution whose optimal eps-predictor is known in closed form).
#include <catch2/catch.hpp>
#include <cmath>
#include <cstring>

#include "train/ddpm.h"

using namespace genudc;

namespace {

double mean_of(const float* p, int64_t n) {
  double s = 0;
  for (int64_t i = 0; i < n; ++i) s += p[i];
  return s / double(n);
}
double var_of(const float* p, int64_t n, double m) {
  double s = 0;
  for (int64_t i = 0; i < n; ++i) s += (p[i] - m) * (p[i] - m);
  return s / double(n - 1);
}

// The exact E[eps | x_t] when every element of x0 is iid N(mu, sd^2).
EpsModel gaussian_oracle(const DdpmSchedule& s, double mu, double sd) {
  return [&s, mu, sd](const Tensor& x, const std::vector<int>& t) {
    Tensor eps = Tensor::empty(x.shape());
    const int64_t per = x.numel() / x.size(0);
    for (int64_t n = 0; n < x.size(0); ++n) {
      const double ab = s.alpha_bar[size_t(t[size_t(n)])];
      const double k = std::sqrt(1 - ab) / (ab * sd * sd + 1 - ab);
      for (int64_t i = n * per; i < (n + 1) * per; ++i)
        eps.data()[i] = float(k * (x.data()[i] - std::sqrt(ab) * mu));
    }
    return eps;
  };
}

}  // namespace

TEST_CASE("ddpm: linear schedule endpoints and alpha_bar", "[train][ddpm]") {
  DdpmSchedule s = DdpmSchedule::linear(1000, 1e-4, 0.02);
  REQUIRE(s.T == 1000);
  REQUIRE(s.beta.front() == Approx(1e-4).epsilon(1e-12));
  REQUIRE(s.beta.back() == Approx(0.02).epsilon(1e-12));
  REQUIRE(s.beta[500] - s.beta[499] == Approx((0.02 - 1e-4) / 999).epsilon(1e-9));
  // alpha_bar_{T-1} = prod(1 - beta_t); log-sum computed independently here.
  double log_ab = 0;
  for (int t = 0; t < 1000; ++t) log_ab += std::log1p(-(1e-4 + (0.02 - 1e-4) * t / 999.0));
  REQUIRE(s.alpha_bar.back() == Approx(std::exp(log_ab)).epsilon(1e-9));
  for (int t = 1; t < 1000; ++t) REQUIRE(s.alpha_bar[t] < s.alpha_bar[t - 1]);
  REQUIRE_THROWS(DdpmSchedule::linear(1));
  REQUIRE_THROWS(DdpmSchedule::linear(10, 0.5, 0.1));
}

TEST_CASE("ddpm: forward noising matches mean sqrt(ab) x0 and variance 1 - ab", "[train][ddpm]") {
  DdpmSchedule s = DdpmSchedule::linear();
  const std::vector<int> t{0, 100, 500, 900, 999};
  const int64_t per = 40 * 40 * 40;
  Tensor x0 = Tensor::full({5, 1, 40, 40, 40}, 0.7f);
  Rng rng(7);
  Tensor eps = Tensor::normal(x0.shape(), 0, 1, rng);
  Tensor xt = q_sample(s, x0, eps, t);
  REQUIRE(xt.shape() == x0.shape());
  for (size_t n = 0; n < t.size(); ++n) {
    const double ab = s.alpha_bar[size_t(t[n])];
    const float* p = xt.data() + int64_t(n) * per;
    const double m = mean_of(p, per), v = var_of(p, per, m);
    const double se_mean = std::sqrt((1 - ab) / per), se_var_rel = std::sqrt(2.0 / per);
    INFO("t=" << t[n] << " mean " << m << " var " << v);
    REQUIRE(std::abs(m - std::sqrt(ab) * 0.7) < 5 * se_mean);
    REQUIRE(std::abs(v / (1 - ab) - 1) < 5 * se_var_rel);
  }
  REQUIRE_THROWS_WITH(q_sample(s, x0, eps, {0, 1}), Catch::Contains("timesteps"));
  REQUIRE_THROWS_WITH(q_sample(s, x0, eps, {0, 1, 2, 3, 1000}), Catch::Contains("outside"));
}

TEST_CASE("ddpm: noise_batch draws t in 0..T-1 and returns consistent x_t", "[train][ddpm]") {
  DdpmSchedule s = DdpmSchedule::linear(50);
  Rng rng(3);
  Tensor x0 = Tensor::uniform({400, 2}, -1, 1, rng);
  NoisedBatch nb = noise_batch(s, x0, rng);
  std::vector<int> seen(50, 0);
  for (int t : nb.t) seen[size_t(t)]++;
  int distinct = 0;
  for (int c : seen) distinct += c > 0;
  REQUIRE(distinct >= 45);  // 400 draws over 50 values: all but a few appear
  Tensor again = q_sample(s, x0, nb.eps, nb.t);
  REQUIRE(std::memcmp(again.data(), nb.x_t.data(), sizeof(float) * 800) == 0);
}

TEST_CASE("ddpm: DDIM timesteps are evenly spaced from 0", "[train][ddpm]") {
  std::vector<int> ts = ddim_timesteps(1000, 50);
  REQUIRE(ts.size() == 50);
  REQUIRE(ts.front() == 0);
  for (size_t i = 1; i < ts.size(); ++i) REQUIRE(ts[i] - ts[i - 1] == 20);
  REQUIRE(ddim_timesteps(1000, 1000).back() == 999);
  REQUIRE_THROWS(ddim_timesteps(1000, 0));
  REQUIRE_THROWS(ddim_timesteps(1000, 1001));
}

TEST_CASE("ddpm: samplers have the requested shape and are bitwise deterministic", "[train][ddpm]") {
  DdpmSchedule s = DdpmSchedule::linear(100);
  EpsModel model = [](const Tensor& x, const std::vector<int>& t) {
    Tensor e = Tensor::empty(x.shape());
    const int64_t per = x.numel() / x.size(0);
    for (int64_t i = 0; i < x.numel(); ++i) e.data()[i] = 0.5f * std::tanh(x.data()[i]) + 1e-3f * float(t[size_t(i / per)]);
    return e;
  };
  const Shape shape{2, 3, 4, 4, 4};
  auto run = [&](bool ddim, uint64_t seed) {
    Rng rng(seed);
    SamplerOptions o;
    o.eta = 0.5;
    return ddim ? sample_ddim(s, model, shape, 10, rng, o) : sample_ddpm(s, model, shape, rng, o);
  };
  for (bool ddim : {false, true}) {
    Tensor a = run(ddim, 11), b = run(ddim, 11), c = run(ddim, 12);
    REQUIRE(a.shape() == shape);
    REQUIRE(std::memcmp(a.data(), b.data(), sizeof(float) * size_t(a.numel())) == 0);
    REQUIRE(std::memcmp(a.data(), c.data(), sizeof(float) * size_t(a.numel())) != 0);
    for (float v : a.to_vector()) REQUIRE(std::isfinite(v));
  }
  EpsModel wrong = [](const Tensor& x, const std::vector<int>&) { return Tensor::zeros({1}); };
  Rng rng(1);
  REQUIRE_THROWS_WITH(sample_ddim(s, wrong, shape, 5, rng), Catch::Contains("model output"));
}

TEST_CASE("ddpm: both samplers recover a Gaussian data distribution with the exact eps model",
          "[train][ddpm]") {
  DdpmSchedule s = DdpmSchedule::linear(1000);
  const double mu = 0.2, sd = 0.3;
  EpsModel oracle = gaussian_oracle(s, mu, sd);
  const Shape shape{4, 2, 8, 8, 8};
  const int64_t n = shape.numel();
  SamplerOptions o;
  o.clip_x0 = false;
  auto sd_error = [&](int ddim_steps) {  // 0: ancestral DDPM
    Rng rng(5);
    Tensor x = ddim_steps ? sample_ddim(s, oracle, shape, ddim_steps, rng, o) : sample_ddpm(s, oracle, shape, rng, o);
    const double m = mean_of(x.data(), n), sdev = std::sqrt(var_of(x.data(), n, m));
    INFO("steps " << ddim_steps << " mean " << m << " sd " << sdev);
    REQUIRE(std::abs(m - mu) < 0.02);
    return std::abs(sdev / sd - 1);
  };
  REQUIRE(sd_error(0) < 0.03);
  // DDIM is a first-order ODE solver: its error shrinks with the step count.
  const double e50 = sd_error(50), e250 = sd_error(250);
  REQUIRE(e250 < 0.03);
  REQUIRE(e250 < e50);
}
