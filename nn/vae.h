// genudc VAE over the face grid F (3 x X^3 in [-1, 1]), or concat(F, V) (6 channels) for joint_fv.
//
//   encoder: conv_in -> down.{l}: res.{r}, downsample (l < L-1) -> mid: res1, res2 -> norm_out, conv_out
//            (2c channels: mu = [0, c), logvar = [c, 2c), logvar clamped to [-30, 20] as in LDM)
//   decoder: conv_in (c -> top width) -> mid: res1, res2 -> up.{l} (l = L-1..0): res.{r}, upsample (l > 0)
//            -> norm_out, conv_out (in_channels), linear output (targets in [-1, 1]; thresholded at 0)
//
// Training uses the reparameterised sample z = mu + exp(logvar / 2) * eps; the latent used downstream
// (the diffusion's data, and encode_latent()) is mu, without reparameterisation, as the paper does.
#pragma once
#include "nn/blocks.h"
#include "nn/config.h"

namespace genudc::nn {

class VaeEncoder : public Module {
 public:
  VaeEncoder(const ModelConfig& cfg, Rng& rng);
  Tensor forward(const Tensor& x) const;  // x (N, in, X, X, X) -> (N, 2c, r, r, r)

 private:
  struct Level : Module {
    ModuleList<ResBlock>* res = nullptr;
    Downsample* down = nullptr;
  };
  Conv3d* conv_in_;
  std::vector<Level*> levels_;
  ResBlock* mid_res1_;
  ResBlock* mid_res2_;
  GroupNorm* norm_out_;
  Conv3d* conv_out_;
};

class VaeDecoder : public Module {
 public:
  VaeDecoder(const ModelConfig& cfg, Rng& rng);
  Tensor forward(const Tensor& z) const;  // z (N, c, r, r, r) -> (N, in, X, X, X)

 private:
  struct Level : Module {
    ModuleList<ResBlock>* res = nullptr;
    Upsample* up = nullptr;
  };
  Conv3d* conv_in_;
  ResBlock* mid_res1_;
  ResBlock* mid_res2_;
  std::vector<Level*> levels_;  // execution order (deepest first)
  GroupNorm* norm_out_;
  Conv3d* conv_out_;
};

struct VaeLoss {
  Tensor total;  // recon + kl_weight * kl, shape ()
  Tensor recon;  // mean squared error over all elements
  Tensor kl;     // mean over latent elements of KL(N(mu, sigma^2) || N(0, 1))
};

// Parameters: encoder.*, decoder.*.
class Vae : public Module {
 public:
  Vae(const ModelConfig& cfg, Rng& rng);
  struct Posterior {
    Tensor mu, logvar;  // (N, c, r, r, r) each
  };
  Posterior encode(const Tensor& x) const;           // x (N, in, X, X, X)
  Tensor encode_latent(const Tensor& x) const { return encode(x).mu; }
  Tensor decode(const Tensor& z) const;              // z (N, c, r, r, r) -> (N, in, X, X, X)
  // One training forward: reparameterised sample (eps from rng), reconstruction, losses.
  VaeLoss loss(const Tensor& x, Rng& rng) const;
  const ModelConfig& config() const { return cfg_; }

 private:
  ModelConfig cfg_;
  VaeEncoder* encoder_;
  VaeDecoder* decoder_;
};

}  // namespace genudc::nn
