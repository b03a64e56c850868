#include "nn/config.h"

#include <cmath>
#include <stdexcept>

#include <nlohmann/json.hpp>

#include "tensor/json_reader.h"
#include "tensor/json_text.h"

namespace genudc::nn {

using json = nlohmann::json;

namespace {

[[noreturn]] void bad(const std::string& where, const std::string& problem) {
  throw std::invalid_argument(where + ": " + problem);
}

void read_config(const json& j, const std::string& where, VaeConfig& c);
void read_config(const json& j, const std::string& where, UNetConfig& c);
void read_config(const json& j, const std::string& where, ModelConfig& c);

// A nested config object: read by its own read_config, errors named "<where>.<key>".
template <class T>
void read_object(StrictJsonReader& r, const char* key, T& out) {
  if (const json* v = r.child(key)) read_config(*v, r.at(key), out);
}

void read_config(const json& j, const std::string& where, VaeConfig& c) {
  StrictJsonReader r(j, where);
  r.read("latent_channels", c.latent_channels);
  r.read("base_channels", c.base_channels);
  r.read("channel_mults", c.channel_mults);
  r.read("num_res_blocks", c.num_res_blocks);
  r.read("max_groups", c.max_groups);
  r.read("kl_weight", c.kl_weight);
  r.finish();
}

void read_config(const json& j, const std::string& where, UNetConfig& c) {
  StrictJsonReader r(j, where);
  r.read("base_channels", c.base_channels);
  r.read("channel_mults", c.channel_mults);
  r.read("num_res_blocks", c.num_res_blocks);
  r.read("attention_resolutions", c.attention_resolutions);
  r.read("heads", c.heads);
  r.read("max_groups", c.max_groups);
  r.read("zero_init_out", c.zero_init_out);
  r.read("mid_attention", c.mid_attention);
  r.finish();
}

void read_config(const json& j, const std::string& where, ModelConfig& c) {
  StrictJsonReader r(j, where);
  r.read("resolution", c.resolution);
  r.read("joint_fv", c.joint_fv);
  read_object(r, "vae", c.vae);
  read_object(r, "diffusion", c.diffusion);
  read_object(r, "refiner", c.refiner);
  r.finish();
}

// Sizes are positive and at most kMaxSize (4096): a hostile config fails here instead of allocating
// a model of 2^40 weights (or overflowing int in channel products) later.
constexpr int kMaxSize = 4096;
void positive(const std::string& where, int v) {
  if (v <= 0) bad(where, "must be positive, got " + std::to_string(v));
  if (v > kMaxSize) bad(where, "must be at most " + std::to_string(kMaxSize) + ", got " + std::to_string(v));
}

// Level widths base * mult, each at most kMaxSize.
void validate_mults(const std::string& where, const std::vector<int>& mults, int base) {
  if (mults.empty() || mults.size() > 9) bad(where, "must list 1 to 9 levels");
  for (int m : mults) {
    positive(where, m);
    if (int64_t(m) * base > kMaxSize)
      bad(where, "level width " + std::to_string(int64_t(m) * base) + " exceeds " + std::to_string(kMaxSize));
  }
}

// Checks a U-Net over a cube of extent `res`; returns nothing, throws naming "<where>.<field>".
void validate_unet(const std::string& where, const UNetConfig& c, int res) {
  positive(where + ".base_channels", c.base_channels);
  if (c.base_channels % 2 != 0) bad(where + ".base_channels", "must be even (timestep embedding)");
  validate_mults(where + ".channel_mults", c.channel_mults, c.base_channels);
  positive(where + ".num_res_blocks", c.num_res_blocks);
  positive(where + ".heads", c.heads);
  positive(where + ".max_groups", c.max_groups);
  const int levels = int(c.channel_mults.size());
  if (res % (1 << (levels - 1)) != 0)
    bad(where + ".channel_mults", std::to_string(levels) + " levels need the extent " + std::to_string(res) +
                                      " to be divisible by " + std::to_string(1 << (levels - 1)));
  for (int a : c.attention_resolutions) {
    bool found = false;
    for (int l = 0; l < levels; ++l) found |= (res >> l) == a;
    if (!found) bad(where + ".attention_resolutions", std::to_string(a) + " is not one of the level extents (" +
                                                          std::to_string(res) + " halved per level)");
  }
  for (int l = 0; l < levels; ++l)
    if ((c.base_channels * c.channel_mults[l]) % c.heads != 0)
      bad(where + ".heads", "width " + std::to_string(c.base_channels * c.channel_mults[l]) +
                                " is not divisible into " + std::to_string(c.heads) + " heads");
}

}  // namespace

int ModelConfig::latent_resolution() const {
  return resolution >> (int(vae.channel_mults.size()) - 1);
}

Shape ModelConfig::latent_shape() const {
  const int64_t r = latent_resolution();
  return Shape{int64_t(vae.latent_channels), r, r, r};
}

void ModelConfig::validate() const {
  positive("model.resolution", resolution);
  if (resolution > 512) bad("model.resolution", "must be at most 512, got " + std::to_string(resolution));
  positive("model.vae.latent_channels", vae.latent_channels);
  positive("model.vae.base_channels", vae.base_channels);
  validate_mults("model.vae.channel_mults", vae.channel_mults, vae.base_channels);
  positive("model.vae.num_res_blocks", vae.num_res_blocks);
  positive("model.vae.max_groups", vae.max_groups);
  if (!std::isfinite(vae.kl_weight) || vae.kl_weight < 0)
    bad("model.vae.kl_weight", "must be finite and >= 0, got " + std::to_string(vae.kl_weight));
  const int downs = int(vae.channel_mults.size()) - 1;
  if (downs > 8 || resolution % (1 << downs) != 0)
    bad("model.vae.channel_mults", std::to_string(downs) + " downsamplings need the resolution " +
                                       std::to_string(resolution) + " to be divisible by " + std::to_string(1 << downs));
  validate_unet("model.diffusion", diffusion, latent_resolution());
  validate_unet("model.refiner", refiner, resolution);
}

void to_json(json& j, const VaeConfig& c) {
  j = json{{"latent_channels", c.latent_channels}, {"base_channels", c.base_channels},
           {"channel_mults", c.channel_mults},     {"num_res_blocks", c.num_res_blocks},
           {"max_groups", c.max_groups},           {"kl_weight", c.kl_weight}};
}

void to_json(json& j, const UNetConfig& c) {
  j = json{{"base_channels", c.base_channels},
           {"channel_mults", c.channel_mults},
           {"num_res_blocks", c.num_res_blocks},
           {"attention_resolutions", c.attention_resolutions},
           {"heads", c.heads},
           {"max_groups", c.max_groups},
           {"zero_init_out", c.zero_init_out},
           {"mid_attention", c.mid_attention}};
}

void to_json(json& j, const ModelConfig& c) {
  j = json{{"resolution", c.resolution},
           {"joint_fv", c.joint_fv},
           {"vae", c.vae},
           {"diffusion", c.diffusion},
           {"refiner", c.refiner}};
}

void from_json(const json& j, VaeConfig& c) { read_config(j, "vae", c); }
void from_json(const json& j, UNetConfig& c) { read_config(j, "unet", c); }
void from_json(const json& j, ModelConfig& c) { c = model_config_from_json(j); }

ModelConfig model_config_from_json(const json& j, const std::string& where) {
  ModelConfig c;
  read_config(j, where, c);
  try {
    c.validate();
  } catch (const std::invalid_argument& e) {
    // validate() names fields "model.<...>"; re-anchor them at `where`.
    std::string msg = e.what();
    if (where != "model" && msg.rfind("model", 0) == 0) msg = where + msg.substr(5);
    throw std::invalid_argument(msg);
  }
  return c;
}

std::string model_config_to_string(const ModelConfig& c) { return json_text(json(c)); }

std::vector<std::string> model_preset_names() { return {"paper-64", "paper-128", "tiny-32", "tiny-16"}; }

ModelConfig model_preset(const std::string& name) {
  ModelConfig c;
  if (name == "paper-64" || name == "paper-128") {
    // The paper's setup: F 3 x 64^3 -> latent 64 x 16^3 (paper-128: 64 x 32^3).
    c.resolution = name == "paper-64" ? 64 : 128;
    c.vae = VaeConfig{64, 32, {1, 2, 4}, 1, 32, 1e-6};
    c.diffusion = UNetConfig{64, {1, 2, 4}, 2, {8, 4}, 4, 32, true, true};
    if (name == "paper-128") c.diffusion = UNetConfig{64, {1, 2, 2, 4}, 2, {8, 4}, 4, 32, true, true};
    c.refiner = UNetConfig{32, {1, 2, 4, 4}, 1, {}, 1, 32, false, false};
  } else if (name == "tiny-32") {
    c.resolution = 32;  // latent 8 x 8^3
    c.vae = VaeConfig{8, 16, {1, 2, 2}, 1, 8, 1e-6};
    c.diffusion = UNetConfig{32, {1, 2}, 1, {4}, 2, 8, true, true};
    c.refiner = UNetConfig{16, {1, 2, 2}, 1, {}, 1, 8, false, false};
  } else if (name == "tiny-16") {
    c.resolution = 16;  // latent 4 x 4^3
    c.vae = VaeConfig{4, 16, {1, 2, 2}, 1, 8, 1e-6};
    c.diffusion = UNetConfig{32, {1, 2}, 1, {2}, 2, 8, true, true};
    c.refiner = UNetConfig{16, {1, 2}, 1, {}, 1, 8, false, false};
  } else {
    std::string names;
    for (const auto& n : model_preset_names()) names += (names.empty() ? "" : ", ") + n;
    throw std::invalid_argument("unknown model preset '" + name + "' (known: " + names + ")");
  }
  c.validate();
  return c;
}

}  // namespace genudc::nn
