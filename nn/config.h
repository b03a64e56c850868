// genudc model configs: the architecture of the three networks, as JSON.
//
// A ModelConfig is the "model" object of a run config (configs/*.json, owned by the trainer); it holds
// only independent values: channel counts, resolutions and the I/O of each network follow from it
// (vae_channels(), latent_shape(), ...). JSON parsing is strict: unknown keys, wrong types and bad
// values throw std::invalid_argument naming the key ("model.vae.channel_mults: ...").
//
//   {"resolution": 64, "joint_fv": false,
//    "vae":       {"latent_channels": 64, "base_channels": 32, "channel_mults": [1, 2, 4],
//                  "num_res_blocks": 1, "max_groups": 32, "kl_weight": 1e-6},
//    "diffusion": {"base_channels": 128, "channel_mults": [1, 2, 2], "num_res_blocks": 2,
//                  "attention_resolutions": [8, 4], "heads": 4, "max_groups": 32, "zero_init_out": true,
//                  "mid_attention": true},
//    "refiner":   {...same keys as diffusion...}}
//
// Missing keys take the defaults below. Presets: "paper-64", "paper-128", "tiny-32", "tiny-16".
#pragma once
#include <string>
#include <vector>

#include <nlohmann/json_fwd.hpp>

#include "tensor/tensor.h"

namespace genudc::nn {

// The VAE over F (or F and V concatenated, joint_fv): len(channel_mults) - 1 stride-2 downsamplings.
struct VaeConfig {
  int latent_channels = 64;
  int base_channels = 32;
  std::vector<int> channel_mults{1, 2, 4};  // widths base * mult per level; levels - 1 downsamplings
  int num_res_blocks = 1;                   // per level
  int max_groups = 32;
  double kl_weight = 1e-6;                  // loss = mse + kl_weight * mean KL
};

// A 3D U-Net (ADM layout): levels with num_res_blocks ResBlocks each, attention at the listed spatial
// extents, a middle ResBlock-Attention-ResBlock, skip concatenation on the way up.
struct UNetConfig {
  int base_channels = 64;
  std::vector<int> channel_mults{1, 2, 4};
  int num_res_blocks = 2;
  std::vector<int> attention_resolutions{};  // spatial extents (e.g. 8 = at 8^3) with attention blocks
  int heads = 1;
  int max_groups = 32;
  bool zero_init_out = true;  // zero the output conv and each ResBlock's conv2 (ADM)
  bool mid_attention = true;  // an attention block between the two middle ResBlocks
};

struct ModelConfig {
  int resolution = 64;    // X: F and V are 3 x X^3
  bool joint_fv = false;  // the paper's ablation: one LDM over concat(F, V) (6 channels), no refiner
  VaeConfig vae;
  UNetConfig diffusion;
  UNetConfig refiner;

  int vae_channels() const { return joint_fv ? 6 : 3; }
  int latent_resolution() const;  // X / 2^(len(vae.channel_mults) - 1)
  Shape latent_shape() const;     // (latent_channels, r, r, r)
  void validate() const;          // throws std::invalid_argument naming the bad field
};

ModelConfig model_preset(const std::string& name);  // throws listing the preset names
std::vector<std::string> model_preset_names();

// JSON <-> config (nlohmann ADL hooks; from_json validates, strictly).
void to_json(nlohmann::json& j, const VaeConfig& c);
void to_json(nlohmann::json& j, const UNetConfig& c);
void to_json(nlohmann::json& j, const ModelConfig& c);
void from_json(const nlohmann::json& j, VaeConfig& c);
void from_json(const nlohmann::json& j, UNetConfig& c);
void from_json(const nlohmann::json& j, ModelConfig& c);
// Parse with error messages prefixed by `where` (e.g. "configs/tiny-32.json: model").
ModelConfig model_config_from_json(const nlohmann::json& j, const std::string& where = "model");
std::string model_config_to_string(const ModelConfig& c);  // compact JSON (checkpoint metadata)

}  // namespace genudc::nn
