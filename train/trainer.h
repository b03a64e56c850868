// The three training stages of GenUDC and their shared loop.
//
//   vae:       F (or concat(F, V) with model.joint_fv) in [-1, 1] -> VAE, loss MSE + kl_weight * KL.
//   diffusion: the training shapes encoded once by the trained VAE (mu, no reparameterisation), cached
//              in RUN_DIR/latents.safetensors, min-max normalised per channel to [-1, 1] (statistics
//              in the checkpoint); eps-prediction U-Net, L1 loss on eps, EMA of the weights.
//   refiner:   F in [-1, 1] -> V in [-1, 1] (2v - 1), MSE over the cubes that carry a vertex.
//
// The loop: AdamW with linear warm-up then a constant lr, gradient clipping by global norm, a progress
// bar (loss, steps/s, ETA), RUN_DIR/<stage>_loss.csv with every step, and RUN_DIR/<stage>.ckpt written
// atomically every checkpoint_every steps and at the end, holding the weights, the AdamW state, the
// EMA, the step, the Rng state and the loss log. `resume` continues from the checkpoint and gives the
// same losses, bit for bit, as an uninterrupted run on the same thread count: the data order is a pure
// function of the step (train/dataset.h) and everything else that evolves is in the checkpoint.
#pragma once
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "train/dataset.h"
#include "train/run_config.h"

namespace genudc {

struct TrainOptions {
  std::string run_dir;
  int64_t steps = -1;     // total steps of the stage; -1 = the config's
  bool resume = false;    // continue from RUN_DIR/<stage>.ckpt
  bool progress = true;   // progress bar on stderr
};

struct LossRow {
  int64_t step = 0;  // 1-based: the loss of the step that made `step` updates
  float loss = 0, lr = 0, grad_norm = 0;
  std::vector<float> extra;  // stage-specific (vae: recon, kl)
};

struct TrainResult {
  std::string stage;
  int64_t start_step = 0, steps = 0;  // resumed from start_step, ran to steps
  double seconds = 0;                 // wall time of this invocation
  std::vector<LossRow> log;           // the whole log, resumed part included
  std::string checkpoint;             // path
};

// Trains `stage` ("vae", "diffusion", "refiner") on `data` (all shapes; the config's split decides
// which are trained on). Writes RUN_DIR/config.json on first use and refuses a different config later.
TrainResult train_stage(const std::string& stage, const RunConfig& cfg, const std::vector<UdcGrid>& data,
                        const TrainOptions& opt);

// Optimisation steps of one stage outside a run folder, for `genudc bench train`: the same step as
// train_stage (forward, backward, clipping, AdamW, EMA) on all of `data` with the config's batch;
// the diffusion stage trains on random latents of the config's latent shape (no VAE needed).
class StepRunner {
 public:
  StepRunner(const std::string& stage, const RunConfig& cfg, const std::vector<UdcGrid>& data);
  ~StepRunner();
  float step();  // returns the loss
  int64_t parameter_count() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// Learning rate at update `step` (0-based): lr * min(1, (step + 1) / warmup).
float warmup_lr(const StageConfig& s, int64_t step);

// The CSV text of a loss log ("step,loss,lr,grad_norm[,extra names]"), floats in round-trip form.
std::string loss_log_csv(const std::string& stage, const std::vector<LossRow>& log);

// Paths inside a run folder.
std::string checkpoint_path(const std::string& run_dir, const std::string& stage);
std::string loss_csv_path(const std::string& run_dir, const std::string& stage);
std::string latent_cache_path(const std::string& run_dir);

// Per-channel statistics of the cached latents and the normalisation the diffusion trains in
// (ddpm.latent_norm):
//   minmax  z_norm = 2 (z - min) / (max - min) - 1: the cache spans [-1, 1] exactly;
//   std     z_norm = (z - mean) / std: unit variance per channel, as latent diffusion scales its
//           latents; `bound` = the largest |z_norm| of the cache, the sampler's x0 clip.
// With minmax the cache's spread can be far below the noise's (one outlier stretches the range), so
// that the diffusion sees almost only noise; `genudc diagnose` shows the spread.
struct LatentStats {
  std::string mode = "minmax";  // "minmax" | "std"
  std::vector<float> min, max;  // minmax: one per latent channel
  std::vector<float> mean, std; // std: one per latent channel
  float bound = 1.0f;           // |z_norm| <= bound over the cache
  void normalize(Tensor& z) const;    // in place, z (N, c, ...)
  void denormalize(Tensor& z) const;  // in place
  // minmax: "min0,min1,...;max0,max1,..."; std: "std;mean0,...;std0,...;bound"; round-trip floats.
  std::string to_string() const;
  static LatentStats from_string(const std::string& s);  // throws std::invalid_argument
  // Over all items and voxels of each channel.
  static LatentStats of(const Tensor& z, const std::string& mode = "minmax");
};

}  // namespace genudc
