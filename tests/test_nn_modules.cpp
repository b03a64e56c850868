// nn modules: registration and names, PyTorch init, configs (JSON, strict errors, presets), model
// shapes, the vertex mask, determinism, and memory after a training step.
#include <catch2/catch.hpp>
#include <cmath>
#include <cstdlib>
#include <nlohmann/json.hpp>

#include "nn/adamw.h"
#include "nn/unet.h"
#include "nn/vae.h"
#include "tensor/autograd.h"
#include "tensor/ops.h"
#include "tensor/rng.h"
#include "tensor/storage.h"

using namespace genudc;
using namespace genudc::nn;
using json = nlohmann::json;

namespace {

bool has_name(const NamedTensors& named, const std::string& name) {
  for (auto& [n, t] : named)
    if (n == name) return true;
  return false;
}

// A tiny config: X = 8, latent 2 x 2^3; every network a couple of levels.
ModelConfig tiny_config() {
  ModelConfig c;
  c.resolution = 8;
  c.vae = VaeConfig{2, 4, {1, 2, 2}, 1, 2, 0.01f};
  c.diffusion = UNetConfig{4, {1, 2}, 1, {2}, 2, 2, true};
  c.refiner = UNetConfig{4, {1, 2}, 1, {}, 1, 2, false};
  c.validate();
  return c;
}

}  // namespace

TEST_CASE("nn: registration gives dotted names in order, counts, train/eval", "[nn]") {
  Rng rng(1);
  ResBlock rb(ResBlockOptions(4, 6).temb_channels(8).max_groups(2), rng);
  const NamedTensors p = rb.named_parameters();
  std::vector<std::string> names;
  for (auto& [n, t] : p) names.push_back(n);
  REQUIRE(names == std::vector<std::string>{"norm1.weight", "norm1.bias", "conv1.weight", "conv1.bias",
                                            "temb_proj.weight", "temb_proj.bias", "norm2.weight", "norm2.bias",
                                            "conv2.weight", "conv2.bias", "skip.weight", "skip.bias"});
  // 4+4 + 6*4*27+6 + 6*8+6 + 6+6 + 6*6*27+6 + 6*4+6
  REQUIRE(rb.parameter_count() == 8 + 654 + 54 + 12 + 978 + 30);
  for (auto& [n, t] : p) {
    REQUIRE(t.requires_grad());
    REQUIRE(t.grad_fn() == nullptr);
  }
  REQUIRE(rb.is_training());
  rb.eval();
  REQUIRE_FALSE(rb.is_training());

  // Same channels: no skip conv. A U-Net nests levels as down.{l}.res.{r}, up.{i}.attn.{r}, mid.*.
  ResBlock same(ResBlockOptions(4, 4), rng);
  REQUIRE_FALSE(has_name(same.named_parameters(), "skip.weight"));
  UNet3d unet(UNetConfig{4, {1, 2}, 1, {2}, 2, 2, true}, UNetIO{2, 2, 4, true}, rng);
  const NamedTensors up = unet.named_parameters();
  for (const char* n : {"time_embed.lin1.weight", "conv_in.weight", "down.0.res.0.conv1.weight",
                        "down.0.down.conv.weight", "down.1.attn.0.qkv.weight", "mid.attn.proj.bias",
                        "up.0.res.1.skip.weight", "up.0.attn.1.norm.weight", "up.0.up.conv.weight",
                        "up.1.res.0.conv2.weight", "norm_out.weight", "conv_out.bias"})
    REQUIRE(has_name(up, n));
  REQUIRE_FALSE(has_name(up, "down.0.attn.0.qkv.weight"));  // level 0 is at extent 4, attention only at 2
  REQUIRE_FALSE(has_name(up, "up.1.up.conv.weight"));
  REQUIRE(norm_groups(64) == 32);
  REQUIRE(norm_groups(16) == 16);
  REQUIRE(norm_groups(48, 32) == 24);
  REQUIRE(norm_groups(7, 4) == 1);
}

TEST_CASE("nn: PyTorch initialisation (kaiming uniform a=sqrt5, bias bound, zero-init outputs)", "[nn]") {
  Rng rng(7);
  Conv3d conv(Conv3dOptions(8, 16, 3), rng);
  const float bound = 1.0f / std::sqrt(8.0f * 27.0f);  // kaiming_uniform(a=sqrt(5)) = 1/sqrt(fan_in)
  REQUIRE(kaiming_uniform_bound(216, std::sqrt(5.0f)) == Approx(bound).epsilon(1e-6));
  double s2 = 0, mx = 0;
  for (float w : conv.weight.to_vector()) {
    s2 += double(w) * w;
    mx = std::max(mx, double(std::abs(w)));
  }
  REQUIRE(mx <= bound);
  REQUIRE(mx > 0.95 * bound);
  REQUIRE(s2 / conv.weight.numel() == Approx(bound * bound / 3.0).epsilon(0.05));  // U(-b, b) variance
  for (float b : conv.bias.to_vector()) REQUIRE(std::abs(b) <= bound);

  Linear lin(LinearOptions(10, 3), rng);
  for (float w : lin.weight.to_vector()) REQUIRE(std::abs(w) <= 1.0f / std::sqrt(10.0f));
  GroupNorm gn(GroupNormOptions(2, 4));
  REQUIRE(gn.weight.to_vector() == std::vector<float>(4, 1.0f));
  REQUIRE(gn.bias.to_vector() == std::vector<float>(4, 0.0f));
  REQUIRE_THROWS_WITH(GroupNorm(GroupNormOptions(3, 4)), Catch::Contains("not divisible"));

  // Same seed, same parameters; the zero-initialised output conv and attention projection are zero.
  Rng a(3), b(3);
  UNet3d u1(UNetConfig{4, {1, 2}, 1, {2}, 2, 2, true}, UNetIO{2, 2, 4, true}, a);
  UNet3d u2(UNetConfig{4, {1, 2}, 1, {2}, 2, 2, true}, UNetIO{2, 2, 4, true}, b);
  const NamedTensors p1 = u1.named_parameters(), p2 = u2.named_parameters();
  for (size_t i = 0; i < p1.size(); ++i) REQUIRE(p1[i].second.to_vector() == p2[i].second.to_vector());
  for (auto& [n, t] : p1) {
    const bool zero = n.rfind("conv_out.", 0) == 0 || n.find(".proj.") != std::string::npos ||
                      n.find(".conv2.") != std::string::npos;
    if (!zero) continue;
    for (float v : t.to_vector()) REQUIRE(v == 0.0f);
  }
}

TEST_CASE("nn config: presets, JSON round trip, strict errors", "[nn]") {
  const ModelConfig p64 = model_preset("paper-64");
  REQUIRE(p64.latent_shape() == Shape{64, 16, 16, 16});
  REQUIRE(model_preset("paper-128").latent_shape() == Shape{64, 32, 32, 32});
  REQUIRE(model_preset("tiny-32").latent_shape() == Shape{8, 8, 8, 8});
  REQUIRE(model_preset("tiny-16").latent_shape() == Shape{4, 4, 4, 4});
  REQUIRE_THROWS_WITH(model_preset("huge"), Catch::Contains("tiny-32"));
  for (const std::string& name : model_preset_names()) {
    const ModelConfig c = model_preset(name);
    const json j = c;
    const ModelConfig back = model_config_from_json(j);
    REQUIRE(json(back) == j);
  }
  // Missing keys take the defaults; the ablation switch makes the VAE 6-channel.
  const ModelConfig d = model_config_from_json(json::parse(R"({"resolution": 32, "joint_fv": true})"));
  REQUIRE(d.vae_channels() == 6);
  REQUIRE(d.latent_resolution() == 8);

  auto err = [](const char* text) {
    try {
      model_config_from_json(json::parse(text), "cfg.json: model");
    } catch (const std::invalid_argument& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  REQUIRE(err(R"({"resolutoin": 32})") == "cfg.json: model.resolutoin: unknown key");
  REQUIRE(err(R"({"vae": {"latent_channel": 8}})") == "cfg.json: model.vae.latent_channel: unknown key");
  REQUIRE(err(R"({"resolution": 32.5})") == "cfg.json: model.resolution: expected an integer, got 32.5");
  REQUIRE(err(R"({"joint_fv": 1})") == "cfg.json: model.joint_fv: expected true or false, got 1");
  REQUIRE(err(R"({"resolution": -4})") == "cfg.json: model.resolution: must be positive, got -4");
  REQUIRE_THAT(err(R"({"resolution": 18})"), Catch::StartsWith("cfg.json: model.vae.channel_mults: 2 downsamplings need the resolution 18"));
  REQUIRE_THAT(err(R"({"resolution": 32, "diffusion": {"attention_resolutions": [3]}})"),
               Catch::StartsWith("cfg.json: model.diffusion.attention_resolutions: 3 is not"));
  REQUIRE_THAT(err(R"({"refiner": {"heads": 3}})"), Catch::StartsWith("cfg.json: model.refiner.heads:"));
  REQUIRE_THAT(err(R"({"vae": {"kl_weight": -1}})"), Catch::StartsWith("cfg.json: model.vae.kl_weight:"));
  REQUIRE_THAT(err(R"({"vae": []})"), Catch::StartsWith("cfg.json: model.vae: expected a JSON object"));
}

TEST_CASE("nn models: shapes of the VAE, the diffusion U-Net and the refiner", "[nn]") {
  Rng rng(5);
  const ModelConfig cfg = tiny_config();
  Vae vae(cfg, rng);
  Tensor x = Tensor::uniform({2, 3, 8, 8, 8}, -1, 1, rng);
  const Vae::Posterior p = vae.encode(x);
  REQUIRE(p.mu.shape() == Shape{2, 2, 2, 2, 2});
  REQUIRE(p.logvar.shape() == Shape{2, 2, 2, 2, 2});
  REQUIRE(vae.decode(p.mu).shape() == x.shape());
  REQUIRE_THROWS_WITH(vae.encode(Tensor::zeros({1, 6, 8, 8, 8})), Catch::Contains("expected x (N, 3, 8, 8, 8)"));
  const VaeLoss l = vae.loss(x, rng);
  REQUIRE(l.total.item() == Approx(l.recon.item() + 0.01f * l.kl.item()).epsilon(1e-5));

  auto unet = make_diffusion_unet(cfg, rng);
  Tensor z = Tensor::normal({2, 2, 2, 2, 2}, 0, 1, rng);
  Tensor t = Tensor::from_vector({2}, {0.0f, 999.0f});
  REQUIRE(unet->forward(z, t).shape() == z.shape());
  REQUIRE_THROWS_WITH(unet->forward(z), Catch::Contains("timesteps"));
  auto refiner = make_refiner(cfg, rng);
  REQUIRE(refiner->forward(x).shape() == x.shape());

  ModelConfig joint = cfg;
  joint.joint_fv = true;
  Vae vae6(joint, rng);
  REQUIRE(vae6.decode(vae6.encode_latent(Tensor::zeros({1, 6, 8, 8, 8}))).shape() == Shape{1, 6, 8, 8, 8});
}

TEST_CASE("nn: timestep embedding values", "[nn]") {
  const Tensor e = timestep_embedding(Tensor::from_vector({2}, {0.0f, 10.0f}), 4);
  REQUIRE(e.shape() == Shape{2, 4});
  // half = 2: freqs 1 and 1/100; [cos(t), cos(t/100), sin(t), sin(t/100)]
  const std::vector<float> v = e.to_vector();
  const std::vector<double> want{1, 1, 0, 0, std::cos(10.0), std::cos(0.1), std::sin(10.0), std::sin(0.1)};
  for (size_t i = 0; i < v.size(); ++i) REQUIRE(v[i] == Approx(want[i]).margin(1e-6));
  REQUIRE_THROWS(timestep_embedding(Tensor::zeros({2}), 3));
}

TEST_CASE("nn: refiner loss averages over the masked cubes only", "[nn]") {
  Tensor pred = Tensor::zeros({1, 3, 2, 2, 2});
  Tensor target = Tensor::zeros({1, 3, 2, 2, 2});
  Tensor mask = Tensor::zeros({1, 1, 2, 2, 2});
  mask.data()[0] = 1.0f;
  target.data()[0] = 1.0f;        // channel 0, masked cube: error 1
  target.data()[8 + 0] = 2.0f;    // channel 1, masked cube: error 4
  target.data()[7] = 100.0f;      // an unmasked cube: ignored
  pred.set_requires_grad(true);
  Tensor l = refiner_loss(pred, target, mask);
  REQUIRE(l.item() == Approx(5.0 / 3.0));
  l.backward();
  REQUIRE(pred.grad().at({0, 0, 0, 0, 0}) == Approx(2.0 * -1.0 / 3.0));
  REQUIRE(pred.grad().at({0, 1, 0, 0, 0}) == Approx(2.0 * -2.0 / 3.0));
  REQUIRE(pred.grad().at({0, 0, 1, 1, 1}) == 0.0f);
  REQUIRE(refiner_loss(pred, target, Tensor::zeros({1, 1, 2, 2, 2})).item() == 0.0f);
}

TEST_CASE("nn: same seed and threads give the same bits; memory returns to params + optimiser state", "[nn]") {
  const ModelConfig cfg = tiny_config();
  auto run = [&](std::vector<float>& losses) {
    Rng rng(11);
    Vae vae(cfg, rng);
    AdamW opt(vae.named_parameters(), AdamWOptions(1e-3f));
    Tensor x = Tensor::uniform({2, 3, 8, 8, 8}, -1, 1, rng);
    allocator_release_cache();
    const size_t base = allocator_stats().live_bytes;  // params + m + v + x
    for (int s = 0; s < 3; ++s) {
      {
        VaeLoss l = vae.loss(x, rng);
        l.total.backward();
        losses.push_back(l.total.item());
      }
      clip_grad_norm(vae.parameters(), 1.0f);
      opt.step();
      opt.zero_grad();
      REQUIRE(allocator_stats().live_bytes == base);
    }
  };
  std::vector<float> a, b;
  run(a);
  run(b);
  REQUIRE(a == b);
  REQUIRE(a[2] != a[0]);
}
