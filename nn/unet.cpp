#include "nn/unet.h"

#include <algorithm>
#include <stdexcept>

#include "tensor/ops.h"

namespace genudc::nn {

UNet3d::UNet3d(const UNetConfig& cfg, const UNetIO& io, Rng& rng) : cfg_(cfg), io_(io) {
  const int levels = int(cfg.channel_mults.size());
  if (levels == 0 || io.resolution % (1 << (levels - 1)) != 0)
    throw std::invalid_argument("UNet3d: extent " + std::to_string(io.resolution) + " is not divisible by 2^" +
                                std::to_string(levels - 1));
  const int temb = io.time_conditioned ? 4 * cfg.base_channels : 0;
  auto res_opt = [&](int cin, int cout) {
    return ResBlockOptions(cin, cout).temb_channels(temb).max_groups(cfg.max_groups).zero_init_out(cfg.zero_init_out);
  };
  auto has_attention = [&](int extent) {
    return std::find(cfg.attention_resolutions.begin(), cfg.attention_resolutions.end(), extent) !=
           cfg.attention_resolutions.end();
  };
  if (io.time_conditioned)
    time_embed_ = &register_module("time_embed", std::make_unique<TimeEmbedding>(cfg.base_channels, temb, rng));

  int ch = cfg.base_channels * cfg.channel_mults[0];
  conv_in_ = &register_module("conv_in",
                              std::make_unique<Conv3d>(Conv3dOptions(io.in_channels, ch, 3).padding(1), rng));
  std::vector<int> skip_channels{ch};
  auto& down = register_module("down", std::make_unique<ModuleList<Level>>());
  int extent = io.resolution;
  for (int l = 0; l < levels; ++l) {
    Level& level = down.push_back(std::make_unique<Level>());
    const int out = cfg.base_channels * cfg.channel_mults[l];
    level.res = &level.register_module("res", std::make_unique<ModuleList<ResBlock>>());
    if (has_attention(extent)) level.attn = &level.register_module("attn", std::make_unique<ModuleList<AttentionBlock>>());
    for (int r = 0; r < cfg.num_res_blocks; ++r) {
      level.res->push_back(std::make_unique<ResBlock>(res_opt(ch, out), rng));
      ch = out;
      if (level.attn) level.attn->push_back(std::make_unique<AttentionBlock>(ch, cfg.heads, cfg.max_groups, rng));
      skip_channels.push_back(ch);
    }
    if (l + 1 < levels) {
      level.down = &level.register_module("down", std::make_unique<Downsample>(ch, rng));
      skip_channels.push_back(ch);
      extent /= 2;
    }
    down_.push_back(&level);
  }

  Module& mid = register_group("mid");
  mid_res1_ = &mid.register_module("res1", std::make_unique<ResBlock>(res_opt(ch, ch), rng));
  if (cfg.mid_attention)
    mid_attn_ = &mid.register_module("attn", std::make_unique<AttentionBlock>(ch, cfg.heads, cfg.max_groups, rng));
  mid_res2_ = &mid.register_module("res2", std::make_unique<ResBlock>(res_opt(ch, ch), rng));

  auto& up = register_module("up", std::make_unique<ModuleList<Level>>());
  for (int l = levels - 1; l >= 0; --l) {
    Level& level = up.push_back(std::make_unique<Level>());
    const int out = cfg.base_channels * cfg.channel_mults[l];
    level.res = &level.register_module("res", std::make_unique<ModuleList<ResBlock>>());
    if (has_attention(extent)) level.attn = &level.register_module("attn", std::make_unique<ModuleList<AttentionBlock>>());
    for (int r = 0; r <= cfg.num_res_blocks; ++r) {
      const int skip = skip_channels.back();
      skip_channels.pop_back();
      level.res->push_back(std::make_unique<ResBlock>(res_opt(ch + skip, out), rng));
      ch = out;
      if (level.attn) level.attn->push_back(std::make_unique<AttentionBlock>(ch, cfg.heads, cfg.max_groups, rng));
    }
    if (l > 0) {
      level.up = &level.register_module("up", std::make_unique<Upsample>(ch, rng));
      extent *= 2;
    }
    up_.push_back(&level);
  }

  norm_out_ = &register_module("norm_out",
                               std::make_unique<GroupNorm>(GroupNormOptions(norm_groups(ch, cfg.max_groups), ch)));
  conv_out_ = &register_module("conv_out",
                               std::make_unique<Conv3d>(Conv3dOptions(ch, io.out_channels, 3).padding(1), rng));
  if (cfg.zero_init_out) conv_out_->zero_init();
}

Tensor UNet3d::forward(const Tensor& x, const Tensor& t) const {
  const int64_t r = io_.resolution;
  if (x.dim() != 5 || x.size(1) != io_.in_channels || x.size(2) != r || x.size(3) != r || x.size(4) != r)
    throw std::invalid_argument("UNet3d: expected x (N, " + std::to_string(io_.in_channels) + ", " +
                                std::to_string(r) + ", " + std::to_string(r) + ", " + std::to_string(r) + "), got " +
                                x.shape().str());
  if (time_embed_ && (!t.defined() || t.dim() != 1 || t.size(0) != x.size(0)))
    throw std::invalid_argument("UNet3d: a time-conditioned U-Net needs timesteps t (N) with N = " +
                                std::to_string(x.size(0)));
  const Tensor temb = time_embed_ ? time_embed_->forward(t) : Tensor();  // (N, 4 base)

  Tensor h = conv_in_->forward(x);
  std::vector<Tensor> skips{h};
  for (const Level* level : down_) {
    for (size_t i = 0; i < level->res->size(); ++i) {
      h = (*level->res)[i].forward(h, temb);
      if (level->attn) h = (*level->attn)[i].forward(h);
      skips.push_back(h);
    }
    if (level->down) {
      h = level->down->forward(h);
      skips.push_back(h);
    }
  }
  h = mid_res1_->forward(h, temb);
  if (mid_attn_) h = mid_attn_->forward(h);
  h = mid_res2_->forward(h, temb);
  for (const Level* level : up_) {
    for (size_t i = 0; i < level->res->size(); ++i) {
      h = concat({h, skips.back()}, 1);  // U-Net skip: (N, C + Cskip, ...)
      skips.pop_back();
      h = (*level->res)[i].forward(h, temb);
      if (level->attn) h = (*level->attn)[i].forward(h);
    }
    if (level->up) h = level->up->forward(h);
  }
  return norm_conv(*norm_out_, *conv_out_, h);
}

std::unique_ptr<UNet3d> make_diffusion_unet(const ModelConfig& cfg, Rng& rng) {
  const int c = cfg.vae.latent_channels;
  return std::make_unique<UNet3d>(cfg.diffusion, UNetIO{c, c, cfg.latent_resolution(), true}, rng);
}

std::unique_ptr<UNet3d> make_refiner(const ModelConfig& cfg, Rng& rng) {
  return std::make_unique<UNet3d>(cfg.refiner, UNetIO{3, 3, cfg.resolution, false}, rng);
}

Tensor refiner_loss(const Tensor& pred, const Tensor& target, const Tensor& mask) {
  check_same_shape("refiner_loss", pred.shape(), target.shape());
  if (mask.dim() != 5 || mask.size(1) != 1 || mask.size(0) != pred.size(0) || mask.size(2) != pred.size(2) ||
      mask.size(3) != pred.size(3) || mask.size(4) != pred.size(4))
    throw_shape_error("refiner_loss: mask", mask.shape(), pred.shape());
  double count = 0;
  for (float m : mask.to_vector()) count += m;
  const Tensor d = pred - target;
  const Tensor s = sum(d * d * mask);  // mask (N, 1, ...) broadcasts over the 3 channels
  return count > 0 ? scale(s, float(1.0 / (3.0 * count))) : scale(s, 0.0f);
}

}  // namespace genudc::nn
