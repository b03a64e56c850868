// genudc 3D U-Net (ADM layout) for the latent diffusion (time-conditioned, eps-prediction) and the
// vertex refiner (F -> V, no time).
//
//   conv_in (in -> base * mults[0])
//   down.{l}: res.{r} (+ attn.{r} at attention resolutions) for r < num_res_blocks; down (l < L-1)
//   mid: res1, attn (if mid_attention), res2
//   up.{i} (i = 0 .. L-1, deepest level first): res.{r} over concat(h, skip) for r <= num_res_blocks
//          (+ attn.{r}); up (all but the last)
//   norm_out, conv_out (out channels; zero-init when config.zero_init_out)
//   time_embed (lin1, lin2; temb = 4 * base) when time-conditioned; every ResBlock gets temb.
//
// The spatial extent must be divisible by 2^(L-1).
#pragma once
#include "nn/blocks.h"
#include "nn/config.h"

namespace genudc::nn {

struct UNetIO {
  int in_channels = 3;
  int out_channels = 3;
  int resolution = 16;  // input extent (for attention_resolutions)
  bool time_conditioned = false;
};

class UNet3d : public Module {
 public:
  UNet3d(const UNetConfig& cfg, const UNetIO& io, Rng& rng);
  // x (N, in, R, R, R), t (N) float timesteps (required iff time-conditioned) -> (N, out, R, R, R)
  Tensor forward(const Tensor& x, const Tensor& t = Tensor()) const;
  const UNetConfig& config() const { return cfg_; }
  const UNetIO& io() const { return io_; }

 private:
  struct Level : Module {
    ModuleList<ResBlock>* res = nullptr;
    ModuleList<AttentionBlock>* attn = nullptr;  // attn[r] follows res[r] (levels at attention resolutions)
    Downsample* down = nullptr;
    Upsample* up = nullptr;
  };

  UNetConfig cfg_;
  UNetIO io_;
  TimeEmbedding* time_embed_ = nullptr;
  Conv3d* conv_in_;
  std::vector<Level*> down_, up_;  // up_ in execution order (deepest level first)
  ResBlock* mid_res1_;
  AttentionBlock* mid_attn_ = nullptr;
  ResBlock* mid_res2_;
  GroupNorm* norm_out_;
  Conv3d* conv_out_;
};

// The latent diffusion eps-model of a config: in = out = latent_channels at latent_resolution, with time.
std::unique_ptr<UNet3d> make_diffusion_unet(const ModelConfig& cfg, Rng& rng);
// The vertex refiner: encoded F (N, 3, X, X, X) -> encoded V (N, 3, X, X, X); the grid layout is
// udc/udc_grid.h's, the +-1 encoding train/dataset.h's. No time.
std::unique_ptr<UNet3d> make_refiner(const ModelConfig& cfg, Rng& rng);

// Refiner loss: MSE over the cubes that carry a vertex (docs/models.md says why):
// sum(mask * (pred - target)^2) / (3 * sum(mask)); 0 (with gradient 0) when the mask is empty.
// pred, target (N, 3, X, X, X), mask (N, 1, X, X, X) of 0/1. The mask comes from the caller
// (train/dataset.h vertex_mask): which cubes carry a vertex is the grid layout's business, and nn
// does not know the layout (it sits below udc).
Tensor refiner_loss(const Tensor& pred, const Tensor& target, const Tensor& mask);

}  // namespace genudc::nn
