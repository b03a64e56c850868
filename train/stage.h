// The three training stages of GenUDC behind one interface, made by one factory:
//
//   vae:       F (or concat(F, V) with model.joint_fv) in [-1, 1] -> VAE, loss MSE + kl_weight * KL.
//   diffusion: the training shapes encoded once by the trained VAE (train/latent_cache.h), normalised
//              per channel (train/latent_stats.h); eps-prediction U-Net, L1 loss on eps, EMA of the weights.
//   refiner:   F in [-1, 1] -> V in [-1, 1] (2v - 1), MSE over the cubes that carry a vertex.
#pragma once
#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "nn/checkpoint.h"
#include "nn/module.h"
#include "nn/adamw.h"
#include "tensor/rng.h"
#include "train/dataset.h"
#include "train/run_config.h"

namespace genudc {

class Stage {
 public:
  virtual ~Stage() = default;
  virtual nn::Module& model() = 0;
  virtual nn::Ema* ema() { return nullptr; }
  // The loss of samples [first, last) of update `step`'s batch (step 0-based; the whole batch is
  // [0, batch_size)), the stage's mean over those samples; stage-specific extras appended to `extra`.
  virtual Tensor loss(int64_t step, int first, int last, Rng& rng, std::vector<float>& extra) = 0;
  virtual nn::Metadata meta() const { return {}; }
  virtual void check_meta(const nn::Metadata& m, const std::string& path) const {}
};

// Stage `name` ("vae", "diffusion", "refiner") on the training items of `split`, its weights drawn
// from `init`. The diffusion stage trains on `diffusion_latents()` ((M, c, r, r, r), not yet
// normalised), called only for it and before the network is drawn. Unknown name: std::invalid_argument.
std::unique_ptr<Stage> make_stage(const std::string& name, const RunConfig& cfg, const std::vector<UdcGrid>& data,
                                  const Split& split, Rng& init, const std::function<Tensor()>& diffusion_latents);

// The VAE's input for `picks`: F, or concat(F, V) on the channels with model.joint_fv: (N, 3 or 6, X, X, X).
Tensor vae_input(bool joint_fv, const std::vector<UdcGrid>& data, const std::vector<BatchSampler::Pick>& picks);

// The seed of a stage's loop Rng (the noise draws of the losses), distinct from its init Rng's `sc.seed`.
inline uint64_t loop_rng_seed(const StageConfig& sc) { return sc.seed ^ 0x7a11ULL; }

}  // namespace genudc
