#include "nn/vae.h"

#include <stdexcept>

#include "tensor/ops.h"
#include "tensor/rng.h"

namespace genudc::nn {

static ResBlockOptions vae_res(const VaeConfig& c, int cin, int cout) {
  return ResBlockOptions(cin, cout).max_groups(c.max_groups);
}

VaeEncoder::VaeEncoder(const ModelConfig& cfg, Rng& rng) {
  const VaeConfig& c = cfg.vae;
  const int levels = int(c.channel_mults.size());
  int ch = c.base_channels * c.channel_mults[0];
  conv_in_ = &register_module(
      "conv_in", std::make_unique<Conv3d>(Conv3dOptions(cfg.vae_channels(), ch, 3).padding(1), rng));
  auto& down = register_module("down", std::make_unique<ModuleList<Level>>());
  for (int l = 0; l < levels; ++l) {
    Level& level = down.push_back(std::make_unique<Level>());
    const int out = c.base_channels * c.channel_mults[l];
    level.res = &level.register_module("res", std::make_unique<ModuleList<ResBlock>>());
    for (int r = 0; r < c.num_res_blocks; ++r) {
      level.res->push_back(std::make_unique<ResBlock>(vae_res(c, ch, out), rng));
      ch = out;
    }
    if (l + 1 < levels) level.down = &level.register_module("down", std::make_unique<Downsample>(ch, rng));
    levels_.push_back(&level);
  }
  Module& mid = register_group("mid");
  mid_res1_ = &mid.register_module("res1", std::make_unique<ResBlock>(vae_res(c, ch, ch), rng));
  mid_res2_ = &mid.register_module("res2", std::make_unique<ResBlock>(vae_res(c, ch, ch), rng));
  norm_out_ = &register_module("norm_out",
                               std::make_unique<GroupNorm>(GroupNormOptions(norm_groups(ch, c.max_groups), ch)));
  conv_out_ = &register_module(
      "conv_out", std::make_unique<Conv3d>(Conv3dOptions(ch, 2 * c.latent_channels, 3).padding(1), rng));
}

Tensor VaeEncoder::forward(const Tensor& x) const {
  Tensor h = conv_in_->forward(x);
  for (const Level* level : levels_) {
    for (size_t i = 0; i < level->res->size(); ++i) h = (*level->res)[i].forward(h);
    if (level->down) h = level->down->forward(h);
  }
  h = mid_res2_->forward(mid_res1_->forward(h));
  return norm_conv(*norm_out_, *conv_out_, h);
}

VaeDecoder::VaeDecoder(const ModelConfig& cfg, Rng& rng) {
  const VaeConfig& c = cfg.vae;
  const int levels = int(c.channel_mults.size());
  int ch = c.base_channels * c.channel_mults[levels - 1];
  conv_in_ = &register_module(
      "conv_in", std::make_unique<Conv3d>(Conv3dOptions(c.latent_channels, ch, 3).padding(1), rng));
  Module& mid = register_group("mid");
  mid_res1_ = &mid.register_module("res1", std::make_unique<ResBlock>(vae_res(c, ch, ch), rng));
  mid_res2_ = &mid.register_module("res2", std::make_unique<ResBlock>(vae_res(c, ch, ch), rng));
  auto& up = register_module("up", std::make_unique<ModuleList<Level>>());
  for (int l = levels - 1; l >= 0; --l) {
    Level& level = up.push_back(std::make_unique<Level>());
    const int out = c.base_channels * c.channel_mults[l];
    level.res = &level.register_module("res", std::make_unique<ModuleList<ResBlock>>());
    for (int r = 0; r < c.num_res_blocks; ++r) {
      level.res->push_back(std::make_unique<ResBlock>(vae_res(c, ch, out), rng));
      ch = out;
    }
    if (l > 0) level.up = &level.register_module("up", std::make_unique<Upsample>(ch, rng));
    levels_.push_back(&level);
  }
  norm_out_ = &register_module("norm_out",
                               std::make_unique<GroupNorm>(GroupNormOptions(norm_groups(ch, c.max_groups), ch)));
  conv_out_ = &register_module(
      "conv_out", std::make_unique<Conv3d>(Conv3dOptions(ch, cfg.vae_channels(), 3).padding(1), rng));
}

Tensor VaeDecoder::forward(const Tensor& z) const {
  Tensor h = mid_res2_->forward(mid_res1_->forward(conv_in_->forward(z)));
  for (const Level* level : levels_) {
    for (size_t i = 0; i < level->res->size(); ++i) h = (*level->res)[i].forward(h);
    if (level->up) h = level->up->forward(h);
  }
  return norm_conv(*norm_out_, *conv_out_, h);
}

Vae::Vae(const ModelConfig& cfg, Rng& rng) : cfg_(cfg) {
  cfg.validate();
  encoder_ = &register_module("encoder", std::make_unique<VaeEncoder>(cfg, rng));
  decoder_ = &register_module("decoder", std::make_unique<VaeDecoder>(cfg, rng));
}

Vae::Posterior Vae::encode(const Tensor& x) const {
  const int64_t X = cfg_.resolution;
  if (x.dim() != 5 || x.size(1) != cfg_.vae_channels() || x.size(2) != X || x.size(3) != X || x.size(4) != X)
    throw std::invalid_argument("Vae: expected x (N, " + std::to_string(cfg_.vae_channels()) + ", " +
                                std::to_string(X) + ", " + std::to_string(X) + ", " + std::to_string(X) +
                                "), got " + x.shape().str());
  const int64_t c = cfg_.vae.latent_channels;
  const Tensor moments = encoder_->forward(x);  // (N, 2c, r, r, r)
  return {slice(moments, 1, 0, c), clamp(slice(moments, 1, c, 2 * c), -30.0f, 20.0f)};
}

Tensor Vae::decode(const Tensor& z) const {
  const Shape ls = cfg_.latent_shape();
  if (z.dim() != 5 || z.size(1) != ls[0] || z.size(2) != ls[1] || z.size(3) != ls[2] || z.size(4) != ls[3])
    throw std::invalid_argument("Vae: expected a latent (N, " + std::to_string(ls[0]) + ", " +
                                std::to_string(ls[1]) + ", " + std::to_string(ls[2]) + ", " +
                                std::to_string(ls[3]) + "), got " + z.shape().str());
  return decoder_->forward(z);
}

VaeLoss Vae::loss(const Tensor& x, Rng& rng) const {
  const Posterior p = encode(x);
  const Tensor eps = Tensor::normal(p.mu.shape(), 0.0f, 1.0f, rng);
  const Tensor z = p.mu + exp(scale(p.logvar, 0.5f)) * eps;  // reparameterised sample
  VaeLoss out;
  out.recon = mse_loss(decode(z), x);
  out.kl = kl_normal(p.mu, p.logvar);
  out.total = out.recon + scale(out.kl, float(cfg_.vae.kl_weight));
  return out;
}

}  // namespace genudc::nn
