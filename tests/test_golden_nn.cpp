// Golden test against PyTorch (tests/golden/make_golden_nn.py): a VAE, a diffusion U-Net and a refiner
// U-Net built from the fixture's config, with the parameters given by golden_values() (the same formula
// in the script), must reproduce PyTorch's outputs and every parameter gradient; AdamW (3 steps) and
// clip_grad_norm must reproduce torch.optim.AdamW and torch.nn.utils.clip_grad_norm_.
#include <catch2/catch.hpp>

#include "compare.h"
#include <cmath>
#include <nlohmann/json.hpp>
#include <set>
#include <sstream>

#include "nn/adamw.h"
#include "nn/unet.h"
#include "nn/vae.h"
#include "tensor/ops.h"
#include "tensor/rng.h"
#include "train/dataset.h"
#include "tensor/safetensors.h"

using namespace genudc;
using namespace genudc::nn;

namespace {

const SafeTensors& fixture() {
  static const SafeTensors st = load_safetensors(std::string(GENUDC_SOURCE_DIR) + "/tests/golden/nn_golden.safetensors");
  return st;
}

Tensor get(const std::string& name) {
  const StTensor& s = fixture().get(name, DType::F32);
  const float* p = s.f32();
  return Tensor::from_vector(Shape(s.shape), std::vector<float>(p, p + s.numel()));
}

// The parameter values: a formula of the name (golden_values() in make_golden_nn.py).
void set_golden(Module& m) {
  for (auto& [name, p] : m.named_parameters()) {
    uint32_t h = 2166136261u;
    for (unsigned char ch : name) h = (h ^ ch) * 16777619u;
    const double phase = double(h % 1000) * 0.01;
    const int64_t n = p.numel();
    float* d = p.data();
    for (int64_t i = 0; i < n; ++i) {
      double v = std::sin(0.7 * double(i) + phase);
      if (p.dim() >= 2)
        v = v / std::sqrt(double(n / p.size(0)));
      else if (name.size() >= 6 && name.compare(name.size() - 6, 6, "weight") == 0)
        v = 1.0 + 0.2 * v;
      else
        v = 0.2 * v;
      d[i] = float(v);
    }
  }
}

// |got - want| <= tol * max(0.01, max |want|) everywhere (compare.h; the floor: near-zero gradients
// are sums that cancel to float noise); reports the worst element.
void check_close(const std::string& what, const Tensor& got, const Tensor& want, double tol = 2e-4) {
  INFO(what << ": got " << got.shape().str() << ", want " << want.shape().str());
  REQUIRE(got.shape() == want.shape());
  const testing::Worst w = testing::worst_error(got.to_vector(), want.to_vector(), testing::Tolerance{0, 0, tol, 1e-2});
  INFO(what << ": " << w.str());
  REQUIRE(w.ok());
}

// Every parameter has a fixture gradient "<prefix>.grad.<name>" and vice versa; compares them all.
void check_param_grads(const std::string& prefix, const Module& m) {
  std::set<std::string> want;
  for (const auto& [key, t] : fixture().tensors())
    if (key.rfind(prefix + ".grad.", 0) == 0) want.insert(key.substr(prefix.size() + 6));
  std::set<std::string> have;
  for (auto& [name, p] : m.named_parameters()) {
    have.insert(name);
    REQUIRE(p.grad().defined());
    check_close(prefix + " grad " + name, p.grad(), get(prefix + ".grad." + name));
  }
  REQUIRE(have == want);
}

ModelConfig fixture_config() {
  return model_config_from_json(nlohmann::json::parse(fixture().meta("config")), "golden config");
}

}  // namespace

TEST_CASE("golden nn: VAE encode/decode and gradients vs PyTorch", "[nn][golden]") {
  const ModelConfig cfg = fixture_config();
  Rng rng(0);
  Vae vae(cfg, rng);
  set_golden(vae);
  const Tensor x = get("vae.x");
  const Vae::Posterior p = vae.encode(x);
  check_close("vae mu", p.mu, get("vae.mu"));
  check_close("vae logvar", p.logvar, get("vae.logvar"));
  const Tensor recon = vae.decode(p.mu);
  check_close("vae recon", recon, get("vae.recon"));
  const Tensor loss = mse_loss(recon, x) + scale(kl_normal(p.mu, p.logvar), cfg.vae.kl_weight);
  check_close("vae loss", reshape(loss, {1}), reshape(get("vae.loss"), {1}));
  loss.backward();
  check_param_grads("vae", vae);
}

TEST_CASE("golden nn: diffusion U-Net forward and gradients vs PyTorch", "[nn][golden]") {
  const ModelConfig cfg = fixture_config();
  Rng rng(0);
  auto unet = make_diffusion_unet(cfg, rng);
  set_golden(*unet);
  const Tensor out = unet->forward(get("diffusion.x"), get("diffusion.t"));
  check_close("diffusion out", out, get("diffusion.out"));
  out.backward(get("diffusion.proj"));
  check_param_grads("diffusion", *unet);
}

TEST_CASE("golden nn: refiner forward, vertex mask, masked loss and gradients vs PyTorch", "[nn][golden]") {
  const ModelConfig cfg = fixture_config();
  Rng rng(0);
  auto refiner = make_refiner(cfg, rng);
  set_golden(*refiner);
  const Tensor f = get("refiner.f");
  const Tensor mask = vertex_mask(f);
  REQUIRE(mask.to_vector() == get("refiner.mask").to_vector());
  const Tensor pred = refiner->forward(f);
  check_close("refiner out", pred, get("refiner.out"));
  const Tensor loss = refiner_loss(pred, get("refiner.target"), mask);
  check_close("refiner loss", reshape(loss, {1}), reshape(get("refiner.loss"), {1}));
  loss.backward();
  check_param_grads("refiner", *refiner);
}

TEST_CASE("golden nn: AdamW steps and clip_grad_norm vs PyTorch", "[nn][golden]") {
  Tensor p0 = get("adamw.p0.init"), p1 = get("adamw.p1.init");
  p0.set_requires_grad(true);
  p1.set_requires_grad(true);
  AdamW opt({{"p0", p0}, {"p1", p1}}, AdamWOptions(0.05).weight_decay(0.1));
  for (int s = 0; s < 3; ++s) {
    const std::string k = "adamw.step" + std::to_string(s);
    p0.set_grad(get(k + ".g0"));
    p1.set_grad(get(k + ".g1"));
    opt.step();
    check_close(k + " p0", p0, get(k + ".p0"), 1e-6);
    check_close(k + " p1", p1, get(k + ".p1"), 1e-6);
  }
  REQUIRE(opt.step_count() == 3);
  const NamedTensors st = opt.state();
  REQUIRE(st[0].first == "m.p0");
  check_close("m.p0", st[0].second, get("adamw.m.p0"), 1e-6);
  REQUIRE(st[3].first == "v.p1");
  check_close("v.p1", st[3].second, get("adamw.v.p1"), 1e-6);

  p0.set_grad(get("clip.g0"));
  p1.set_grad(get("clip.g1"));
  const float norm = clip_grad_norm({p0, p1}, 0.5f);
  REQUIRE(norm == Approx(get("clip.norm").item()).epsilon(1e-6));
  check_close("clipped g0", p0.grad(), get("clip.g0_clipped"), 1e-6);
  check_close("clipped g1", p1.grad(), get("clip.g1_clipped"), 1e-6);
}
