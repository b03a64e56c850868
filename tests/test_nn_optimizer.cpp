// The optimizer passes over all parameters at once, in chunks (nn/adamw.cpp): AdamW and the EMA
// against scalar references of torch.optim.AdamW's update and of the moving average, parameters
// without a gradient, and clip_grad_norm's norm and scaling with the same bits for 1 and 2 threads;
// the fused element kernel (nn/adamw_kernel.h) against its scalar reference, bit for bit, and the
// fused step (clip scale + AdamW + EMA in one pass) against the separate passes, bit for bit.
#include <catch2/catch.hpp>
#include <cmath>
#include <memory>

#include "nn/adamw.h"
#include "nn/adamw_kernel.h"
#include "nn/layers.h"
#include "tensor/cpu.h"
#include "tensor/rng.h"

using namespace genudc;
using namespace genudc::nn;

namespace {

// Two Linear layers, 300x300 and 4x3 (90,000 + 312 + 15 scalars: the passes run in parallel and cut
// the big weight into several chunks); the second layer gets no gradient when `partial`.
struct Net : Module {
  Linear *big, *small;
  explicit Net(uint64_t seed) {
    Rng rng(seed);
    big = &register_module("big", std::make_unique<Linear>(LinearOptions(300, 300), rng));
    small = &register_module("small", std::make_unique<Linear>(LinearOptions(3, 4), rng));
  }
  void set_grads(uint64_t seed, bool partial) {
    Rng rng(seed);
    for (auto& [name, p] : named_parameters())
      if (!partial || name.rfind("small", 0) != 0) p.set_grad(Tensor::uniform(p.shape(), -0.1f, 0.1f, rng));
  }
};

std::vector<float> flat(const NamedTensors& ts) {
  std::vector<float> out;
  for (auto& [n, t] : ts)
    for (float v : t.to_vector()) out.push_back(v);
  return out;
}

}  // namespace

TEST_CASE("optimizer: AdamW and the EMA match their scalar updates, 1 and 2 threads alike", "[nn][threads]") {
  const int threads = num_threads();
  std::vector<std::vector<float>> runs;
  for (int t : {1, 2}) {
    set_num_threads(t);
    Net a(1), ref(1);
    Ema ema(a, 0.9f);
    std::vector<float> shadow = flat(ema.shadow());
    AdamW opt(a.named_parameters(), AdamWOptions(1e-2).weight_decay(0.1));
    std::vector<std::vector<float>> m, v;  // the reference's state, per parameter
    for (auto& [n, p] : ref.named_parameters()) {
      m.emplace_back(size_t(p.numel()), 0.0f);
      v.emplace_back(size_t(p.numel()), 0.0f);
    }
    for (int step = 1; step <= 3; ++step) {
      const bool partial = step == 2;  // the small layer has no gradient at step 2: no AdamW update
      a.set_grads(10 + step, partial);
      ref.set_grads(10 + step, partial);
      opt.step();
      ema.update(a);
      // torch.optim.AdamW, one element at a time, in float with the scalars formed in double
      const NamedTensors rp = ref.named_parameters();
      for (size_t i = 0; i < rp.size(); ++i) {
        Tensor p = rp[i].second;
        if (!p.grad().defined()) continue;
        const std::vector<float> g = p.grad().to_vector();
        float* P = p.data();
        const float bias2_sqrt = float(std::sqrt(1.0 - std::pow(0.999, step)));
        const float step_size = float(1e-2 / (1.0 - std::pow(0.9, step)));
        for (size_t j = 0; j < g.size(); ++j) {
          P[j] *= float(1.0 - 1e-2 * 0.1);
          m[i][j] = m[i][j] * 0.9f + float(1.0 - 0.9) * g[j];
          v[i][j] = v[i][j] * 0.999f + float(1.0 - 0.999) * g[j] * g[j];
          P[j] = P[j] + -step_size * m[i][j] / (std::sqrt(v[i][j]) / bias2_sqrt + 1e-8f);
        }
      }
      const std::vector<float> pa = flat(a.named_parameters()), pr = flat(ref.named_parameters());
      // (not bit for bit: the compiler may contract a * b + c into an FMA in one loop and not the other)
      for (size_t j = 0; j < pa.size(); ++j) REQUIRE(pa[j] == Approx(pr[j]).margin(1e-7));
      const std::vector<float> got = flat(ema.shadow());
      for (size_t j = 0; j < pa.size(); ++j) {
        shadow[j] = 0.9f * shadow[j] + (1.0f - 0.9f) * pa[j];
        REQUIRE(got[j] == Approx(shadow[j]).margin(1e-7));
        shadow[j] = got[j];
      }
    }
    REQUIRE(flat(ema.shadow()) != flat(a.named_parameters()));  // the EMA lags the parameters
    runs.push_back(flat(a.named_parameters()));
  }
  set_num_threads(threads);
  REQUIRE(runs[0] == runs[1]);
}

TEST_CASE("optimizer: clip_grad_norm sums in double, scales exactly, same bits for 1 and 2 threads", "[nn][threads]") {
  const int threads = num_threads();
  std::vector<float> norms, grads;
  for (int t : {1, 2}) {
    set_num_threads(t);
    Net a(1);
    a.set_grads(7, true);
    const std::vector<float> before = flat([&] {
      NamedTensors g;
      for (auto& [n, p] : a.named_parameters())
        if (p.grad().defined()) g.emplace_back(n, p.grad());
      return g;
    }());
    double sq = 0;
    for (float x : before) sq += double(x) * x;
    const float norm = clip_grad_norm(a.parameters(), 1.0f);
    REQUIRE(double(norm) == Approx(std::sqrt(sq)).epsilon(1e-7));
    REQUIRE(norm > 1.0f);  // so it clipped
    const float coef = 1.0f / (norm + 1e-6f);
    const std::vector<float> after = a.big->weight.grad().to_vector();
    for (size_t j = 0; j < after.size(); ++j) REQUIRE(after[j] == before[j] * coef);
    REQUIRE_FALSE(a.small->weight.grad().defined());
    norms.push_back(norm);
    grads.insert(grads.end(), after.begin(), after.end());
  }
  set_num_threads(threads);
  REQUIRE(norms[0] == norms[1]);
  REQUIRE(std::equal(grads.begin(), grads.begin() + grads.size() / 2, grads.begin() + grads.size() / 2));
}

TEST_CASE("optimizer kernel: AVX2 adamw_update and ema_blend match the scalar reference bit for bit", "[nn]") {
  Rng rng(5);
  AdamWScalars k;
  k.decay = 0.999f, k.beta1 = 0.9f, k.one_minus_b1 = 0.1f, k.beta2 = 0.999f, k.one_minus_b2 = 0.001f;
  k.bias2_sqrt = 0.0447f, k.neg_step = -0.013f, k.eps = 1e-8f, k.ema_decay = 0.995f;
  for (float scale : {1.0f, 0.37f})
    for (bool ema : {false, true})
      for (int64_t n : {0, 1, 7, 8, 9, 16, 31, 40, 1000}) {
        INFO("n " << n << " scale " << scale << " ema " << ema);
        k.grad_scale = scale;
        auto uni = [&](float lo, float hi) {
          std::vector<float> x(static_cast<size_t>(n));
          for (float& e : x) e = rng.uniform(lo, hi);
          return x;
        };
        std::vector<float> P = uni(-1, 1), M = uni(-0.1f, 0.1f), V = uni(0, 0.01f), G = uni(-1, 1), S = uni(-1, 1);
        if (n > 3) V[3] = 0.0f, G[2] = 0.0f;  // sqrt(0) and a zero gradient
        auto P2 = P, M2 = M, V2 = V, S2 = S;
        adamw_update(k, P.data(), M.data(), V.data(), G.data(), ema ? S.data() : nullptr, n);
        adamw_update_ref(k, P2.data(), M2.data(), V2.data(), G.data(), ema ? S2.data() : nullptr, n);
        REQUIRE(P == P2);
        REQUIRE(M == M2);
        REQUIRE(V == V2);
        REQUIRE(S == S2);
        ema_blend(0.9f, G.data(), S.data(), n);
        ema_blend_ref(0.9f, G.data(), S2.data(), n);
        REQUIRE(S == S2);
      }
}

TEST_CASE("optimizer kernel: AVX2 sum_squares matches its scalar reference bit for bit", "[nn]") {
  Rng rng(6);
  for (int64_t n : {0, 1, 5, 31, 32, 33, 64, 95, 1000, 16384}) {
    INFO("n " << n);
    std::vector<float> G(static_cast<size_t>(n));
    for (float& e : G) e = rng.uniform(-3, 3);
    const double s = sum_squares(G.data(), n);
    REQUIRE(s == sum_squares_ref(G.data(), n));
    double plain = 0;
    for (float g : G) plain += double(g) * g;
    REQUIRE(s == Approx(plain).epsilon(1e-12));
  }
}

TEST_CASE("optimizer: the fused step (clip scale, AdamW, EMA) gives the separate passes' bits", "[nn][threads]") {
  const int threads = num_threads();
  for (int t : {1, 2}) {
    set_num_threads(t);
    Net a(3), b(3);
    Ema ema_a(a, 0.95f), ema_b(b, 0.95f);
    AdamW opt_a(a.named_parameters(), AdamWOptions(1e-2).weight_decay(0.1));
    AdamW opt_b(b.named_parameters(), AdamWOptions(1e-2).weight_decay(0.1));
    for (int step = 1; step <= 3; ++step) {
      const bool partial = step == 2;  // the small layer has no gradient: the EMA still blends it
      opt_a.zero_grad(), opt_b.zero_grad();
      a.set_grads(20 + step, partial);
      b.set_grads(20 + step, partial);
      const float max_norm = step == 3 ? 1e6f : 1.0f;  // steps 1, 2 clip, step 3 does not
      const float norm_a = clip_grad_norm(a.parameters(), max_norm);
      opt_a.step();
      ema_a.update(a);
      const float norm_b = grad_norm(b.parameters());
      REQUIRE(norm_a == norm_b);
      REQUIRE((clip_scale(norm_b, max_norm) < 1.0f) == (step < 3));
      opt_b.step(clip_scale(norm_b, max_norm), &ema_b);
      REQUIRE(flat(a.named_parameters()) == flat(b.named_parameters()));
      REQUIRE(flat(opt_a.state()) == flat(opt_b.state()));
      REQUIRE(flat(ema_a.shadow()) == flat(ema_b.shadow()));
    }
  }
  set_num_threads(threads);
  Net c(4);
  Ema other(c, 0.9f);
  Rng rng(1);
  Linear lone(LinearOptions(3, 4), rng);
  AdamW mismatched(lone.named_parameters(), AdamWOptions());
  REQUIRE_THROWS_AS(mismatched.step(1.0f, &other), std::invalid_argument);
}
