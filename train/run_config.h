// A run config (configs/*.json) fully defines a training run: the model architecture (nn/config.h),
// the data options, the hyper-parameters of each stage, the diffusion schedule and the sampler.
//
//   {"name": "tiny-32",
//    "model": {...nn::ModelConfig...},
//    "data":  {"augment": "mirror", "up_axis": 1, "mirror_axis": 0, "holdout_fraction": 0.1, "seed": 1},
//    "ddpm":  {"timesteps": 1000, "beta_start": 1e-4, "beta_end": 0.02, "ema_decay": 0.999,
//              "latent_copies": 4},
//    "train": {"vae": {...StageConfig...}, "diffusion": {...}, "refiner": {...}},
//    "sample": {"sampler": "ddim", "steps": 50, "clip_x0": true, "f_threshold": 0}}
//
// Parsing is strict (unknown keys, wrong types, bad values throw std::invalid_argument naming the file
// and the key, e.g. "configs/tiny-32.json: train.vae.lr: must be > 0"). Missing keys take the defaults.
#pragma once
#include <cstdint>
#include <string>
#include <vector>

#include "nn/config.h"
#include "tensor/precision.h"
#include "train/augment.h"

namespace genudc {

struct StageConfig {
  int64_t steps = 1000;
  int batch_size = 4;
  float lr = 1e-4f;
  int64_t warmup_steps = 100;  // linear warm-up from lr / warmup to lr
  float weight_decay = 0.0f;
  float grad_clip = 1.0f;      // global L2 norm; 0 = off
  int64_t checkpoint_every = 200;
  uint64_t seed = 1;           // model init, noise draws and the data order of this stage
  // The global batch is cut into `shards` parts whose gradients are summed in a fixed order
  // (train/optim_step.h): N <= shards processes (mpirun -np N) give the same run bit for bit.
  // 1 = one part (a single process only).
  int shards = 1;
  // Operand precision of the products (tensor/precision.h): "bf16" = bf16 operands, fp32 accumulation,
  // fp32 master weights, AdamW and EMA; fp32 where the CPU lacks AVX512-BF16. `--precision` overrides it.
  Precision precision = Precision::fp32;
};

struct DataConfig {
  AugmentMode augment = AugmentMode::mirror;  // which symmetries a training sample may get (train/augment.h)
  int up_axis = 1;                // grid axis that points up (1 = y: synthetic shapes, OBJ convention)
  int mirror_axis = 0;            // the left-right axis that "mirror" flips (0 = x for shapes facing z)
  double holdout_fraction = 0.1;  // held-out split (never trained on)
  uint64_t seed = 1;              // the split
};

// allowed_symmetries of the data config's mode and axes.
std::vector<int> augment_symmetries(const DataConfig& d);

struct DdpmConfig {
  int timesteps = 1000;
  double beta_start = 1e-4, beta_end = 0.02;
  float ema_decay = 0.999f;
  std::string latent_norm = "minmax";  // "minmax" | "std" (train/latent_stats.h)
  int latent_copies = 1;  // latents cached per training shape: identity + (copies - 1) distinct symmetries
                          // of data.augment (at most as many as the mode allows)
};

struct SampleConfig {
  std::string sampler = "ddim";  // "ddpm" (all T steps) or "ddim"
  int steps = 50;                // DDIM steps
  double eta = 0.0;              // DDIM noise: 0 deterministic, 1 as stochastic as ancestral DDPM
  bool clip_x0 = true;
  float f_threshold = 0.0f;      // decoder output above which an edge is flagged (outputs ~ 2F - 1)
};

struct RunConfig {
  std::string name;
  nn::ModelConfig model;
  DataConfig data;
  DdpmConfig ddpm;
  StageConfig vae, diffusion, refiner;
  SampleConfig sample;

  const StageConfig& stage(const std::string& name) const;  // "vae", "diffusion", "refiner"
  StageConfig& stage(const std::string& name);
};

RunConfig run_config_from_json_text(const std::string& text, const std::string& source);
RunConfig load_run_config(const std::string& path);  // FileError / std::invalid_argument naming path
std::string run_config_to_json_text(const RunConfig& c);  // pretty JSON, round-trips exactly

}  // namespace genudc
