// nn gradient checks: every block at tiny sizes, by central differences of the float forward against
// the tape. The primitive ops have their own double-precision checks (tests/gradcheck.h); these check
// the composition. Loss = <block(inputs), R> with a random projection R, accumulated in double;
// checked per tensor (each input and each parameter) along a random direction u:
//   (L(x + h u) - L(x - h u)) / 2h  vs  <dL/dx, u>,
// plus single elements of each tensor, and along one random direction over all tensors at once (for the
// U-Nets, the per-tensor checks cover a random subset of the parameters besides the inputs). Pass: |fd - tape| <= rtol * max(|fd|, |tape|) + atol.
#include <catch2/catch.hpp>

#include "compare.h"
#include <cmath>
#include <functional>
#include <sstream>

#include "nn/unet.h"
#include "nn/vae.h"
#include "tensor/autograd.h"
#include "tensor/ops.h"
#include "tensor/rng.h"
#include "train/dataset.h"

using namespace genudc;
using namespace genudc::nn;

namespace {

struct FdOptions {
  double h = 1e-3;
  double rtol = 2e-2;
  double atol = 2e-3;
  int elements_per_tensor = 3;
  size_t max_params = 1000;  // per-tensor checks of at most this many parameters (random subset)
};

// Randomises every parameter (no zero-initialised convs, GroupNorm affine away from 1 and 0).
void randomise(Module& m, Rng& rng) {
  for (auto& [name, p] : m.named_parameters()) {
    float* d = p.data();
    const float amp = p.dim() >= 2 ? 1.0f / std::sqrt(float(p.numel() / p.size(0))) : 0.3f;
    const float off = (p.dim() == 1 && name.find("norm") != std::string::npos && name.find("weight") != std::string::npos) ? 1.0f : 0.0f;
    for (int64_t i = 0; i < p.numel(); ++i) d[i] = off + amp * rng.uniform(-1.0f, 1.0f);
  }
}

// Checks d<f(), R>/d tensors for every tensor in `wrt` (leaves requiring grad that f reads).
void check_grads(const std::string& what, const std::function<Tensor()>& f, const NamedTensors& wrt,
                 const FdOptions& o = FdOptions()) {
  Rng rng(99);
  Tensor out0;
  {
    NoGradGuard ng;
    out0 = f();
  }
  const Tensor R = Tensor::normal(out0.shape(), 0, 1, rng);
  const std::vector<float> r = R.to_vector();
  auto loss = [&]() {
    NoGradGuard ng;
    const std::vector<float> v = f().to_vector();
    double s = 0;
    for (size_t i = 0; i < v.size(); ++i) s += double(v[i]) * r[i];
    return s;
  };
  for (auto& [name, t] : wrt) Tensor(t).zero_grad();
  f().backward(R);
  std::ostringstream fails;
  double worst = 0;
  auto compare = [&](const std::string& label, double fd, double tape) {
    const double r = testing::error_ratio(tape, fd, testing::Tolerance{o.atol, o.rtol});  // compare.h
    worst = std::max(worst, r);
    if (!(r <= 1)) fails << what << " " << label << ": finite differences " << fd << ", tape " << tape << "\n";
  };
  // Loss difference along direction u (one vector per tensor in `which`): (L(x + h u) - L(x - h u)) / 2h.
  auto directional = [&](const std::vector<size_t>& which, const std::vector<std::vector<float>>& u) {
    std::vector<std::vector<float>> saved;
    for (size_t w : which) {
      Tensor t = wrt[w].second;
      saved.emplace_back(t.data(), t.data() + t.numel());
    }
    double l[2];
    for (int side = 0; side < 2; ++side) {
      const float h = float(side == 0 ? o.h : -o.h);
      for (size_t k = 0; k < which.size(); ++k) {
        Tensor t = wrt[which[k]].second;
        for (int64_t i = 0; i < t.numel(); ++i) t.data()[i] = saved[k][size_t(i)] + h * u[k][size_t(i)];
      }
      l[side] = loss();
    }
    for (size_t k = 0; k < which.size(); ++k) {
      Tensor t = wrt[which[k]].second;
      std::copy(saved[k].begin(), saved[k].end(), t.data());
    }
    return (l[0] - l[1]) / (2 * o.h);
  };
  std::vector<std::vector<float>> grads;
  for (auto& [name, t] : wrt) {
    REQUIRE(t.grad().defined());
    grads.push_back(t.grad().to_vector());
  }
  auto random_direction = [&](size_t w, double& tape) {
    std::vector<float> u(grads[w].size());
    for (size_t i = 0; i < u.size(); ++i) {
      u[i] = rng.uniform(-1.0f, 1.0f);
      tape += double(grads[w][i]) * u[i];
    }
    return u;
  };
  {  // all tensors at once
    std::vector<size_t> all;
    std::vector<std::vector<float>> u;
    double tape = 0;
    for (size_t w = 0; w < wrt.size(); ++w) {
      all.push_back(w);
      u.push_back(random_direction(w, tape));
    }
    compare("(all tensors, one direction)", directional(all, u), tape);
  }
  // per tensor: the non-parameters (inputs) always, a random subset of the parameters
  std::vector<size_t> params, chosen;
  for (size_t w = 0; w < wrt.size(); ++w) (wrt[w].first == "x" || wrt[w].first == "temb" ? chosen : params).push_back(w);
  for (size_t k = 0; k < params.size() && k < o.max_params; ++k) {
    const size_t pick = k + size_t(rng.below(params.size() - k));
    std::swap(params[k], params[pick]);
    chosen.push_back(params[k]);
  }
  for (size_t w : chosen) {
    const std::string& name = wrt[w].first;
    double tape = 0;
    const std::vector<float> u = random_direction(w, tape);
    compare(name + " (direction)", directional({w}, {u}), tape);
    for (int k = 0; k < o.elements_per_tensor; ++k) {
      const size_t i = size_t(rng.below(grads[w].size()));
      std::vector<float> e(grads[w].size(), 0.0f);
      e[i] = 1.0f;
      compare(name + " [" + std::to_string(i) + "]", directional({w}, {e}), grads[w][i]);
    }
  }
  INFO(fails.str());
  INFO(what << ": worst error / bound = " << worst);
  REQUIRE(fails.str().empty());
}

Tensor leaf(const Shape& s, Rng& rng, float lo = -1, float hi = 1) {
  Tensor t = Tensor::uniform(s, lo, hi, rng);
  t.set_requires_grad(true);
  return t;
}

NamedTensors with(NamedTensors params, const std::string& name, const Tensor& t) {
  params.emplace_back(name, t);
  return params;
}

}  // namespace

TEST_CASE("nn grad: ResBlock (skip conv, time embedding) and identity-skip ResBlock", "[nn][grad]") {
  Rng rng(1);
  ResBlock rb(ResBlockOptions(4, 6).temb_channels(5).max_groups(2), rng);
  randomise(rb, rng);
  Tensor x = leaf({2, 4, 3, 4, 5}, rng), temb = leaf({2, 5}, rng);
  check_grads("ResBlock(4->6, temb)", [&] { return rb.forward(x, temb); },
              with(with(rb.named_parameters(), "x", x), "temb", temb));
  ResBlock same(ResBlockOptions(4, 4).max_groups(4), rng);
  randomise(same, rng);
  check_grads("ResBlock(4->4)", [&] { return same.forward(x); }, with(same.named_parameters(), "x", x));
}

TEST_CASE("nn grad: Downsample, Upsample, AttentionBlock (1 and 2 heads)", "[nn][grad]") {
  Rng rng(2);
  Downsample down(3, rng);
  Upsample up(3, rng);
  randomise(down, rng);
  randomise(up, rng);
  Tensor x = leaf({2, 3, 5, 4, 3}, rng);
  check_grads("Downsample", [&] { return down.forward(x); }, with(down.named_parameters(), "x", x));
  check_grads("Upsample", [&] { return up.forward(x); }, with(up.named_parameters(), "x", x));
  for (int heads : {1, 2}) {
    AttentionBlock attn(4, heads, 2, rng);
    randomise(attn, rng);
    Tensor y = leaf({2, 4, 3, 2, 3}, rng);
    check_grads("AttentionBlock heads " + std::to_string(heads), [&] { return attn.forward(y); },
                with(attn.named_parameters(), "x", y));
  }
}

TEST_CASE("nn grad: time embedding MLP", "[nn][grad]") {
  Rng rng(3);
  TimeEmbedding te(6, 8, rng);
  randomise(te, rng);
  Tensor t = Tensor::from_vector({3}, {0.0f, 17.0f, 640.0f});
  check_grads("TimeEmbedding", [&] { return te.forward(t); }, te.named_parameters());
}

TEST_CASE("nn grad: diffusion U-Net and refiner U-Net", "[nn][grad]") {
  Rng rng(4);
  UNet3d unet(UNetConfig{4, {1, 2}, 1, {2}, 2, 2, true}, UNetIO{2, 2, 4, true}, rng);
  randomise(unet, rng);
  Tensor x = leaf({2, 2, 4, 4, 4}, rng);
  Tensor t = Tensor::from_vector({2}, {5.0f, 300.0f});
  check_grads("diffusion U-Net", [&] { return unet.forward(x, t); }, with(unet.named_parameters(), "x", x),
              FdOptions{1e-3, 3e-2, 3e-3, 1, 10});
  UNet3d ref(UNetConfig{2, {1, 2}, 1, {}, 1, 2, false}, UNetIO{3, 3, 4, false}, rng);
  randomise(ref, rng);
  Tensor f = leaf({1, 3, 4, 4, 4}, rng);
  Tensor target = Tensor::uniform({1, 3, 4, 4, 4}, -1, 1, rng);
  const Tensor mask = vertex_mask(f);
  check_grads("refiner loss", [&] { return refiner_loss(ref.forward(f), target, mask); },
              ref.named_parameters(), FdOptions{1e-3, 3e-2, 3e-3, 1, 10});
}

TEST_CASE("nn grad: VAE loss (encoder, decoder, KL), fixed noise", "[nn][grad]") {
  Rng rng(5);
  ModelConfig cfg;
  cfg.resolution = 4;
  cfg.vae = VaeConfig{2, 2, {1, 2}, 1, 2, 0.5f};
  cfg.diffusion = UNetConfig{2, {1}, 1, {}, 1, 2, true};
  cfg.refiner = cfg.diffusion;
  Vae vae(cfg, rng);
  randomise(vae, rng);
  Tensor x = leaf({1, 3, 4, 4, 4}, rng);
  check_grads("VAE loss", [&] { Rng noise(17); return vae.loss(x, noise).total; },
              with(vae.named_parameters(), "x", x), FdOptions{1e-3, 3e-2, 1e-4, 1, 12});
}
