#include "nn/blocks.h"

#include <cmath>
#include <stdexcept>

#include "tensor/ops.h"

namespace genudc::nn {

ResBlock::ResBlock(const ResBlockOptions& opt, Rng& rng) {
  const int cin = opt.in_channels(), cout = opt.out_channels();
  norm1_ = &register_module("norm1", std::make_unique<GroupNorm>(
                                         GroupNormOptions(norm_groups(cin, opt.max_groups()), cin)));
  conv1_ = &register_module("conv1", std::make_unique<Conv3d>(Conv3dOptions(cin, cout, 3).padding(1), rng));
  if (opt.temb_channels() > 0)
    temb_proj_ = &register_module("temb_proj",
                                  std::make_unique<Linear>(LinearOptions(opt.temb_channels(), cout), rng));
  norm2_ = &register_module("norm2", std::make_unique<GroupNorm>(
                                         GroupNormOptions(norm_groups(cout, opt.max_groups()), cout)));
  conv2_ = &register_module("conv2", std::make_unique<Conv3d>(Conv3dOptions(cout, cout, 3).padding(1), rng));
  if (opt.zero_init_out()) conv2_->zero_init();
  if (cin != cout) skip_ = &register_module("skip", std::make_unique<Conv3d>(Conv3dOptions(cin, cout, 1), rng));
}

Tensor ResBlock::forward(const Tensor& x, const Tensor& temb) const {
  if (temb_proj_ && !temb.defined()) throw std::invalid_argument("ResBlock: this block needs a time embedding");
  // x: (N, Cin, D, H, W)
  // norm+SiLU+conv fused: the normalised tensors are recomputed in backward, not kept
  Tensor h = norm_conv(*norm1_, *conv1_, x);  // (N, Cout, D, H, W)
  if (temb_proj_) {
    const Tensor e = temb_proj_->forward(silu(temb));  // (N, Cout)
    h = h + reshape(e, {e.size(0), e.size(1), 1, 1, 1});
  }
  // (skip(x) or x) + conv2(silu(norm2(h))) as one op (the residual added as the conv stores)
  return norm_conv_add(*norm2_, *conv2_, h, skip_ ? skip_->forward(x) : x);
}

Downsample::Downsample(int channels, Rng& rng) {
  conv_ = &register_module(
      "conv", std::make_unique<Conv3d>(Conv3dOptions(channels, channels, 3).stride(2).padding(1), rng));
}

Tensor Downsample::forward(const Tensor& x) const { return conv_->forward(x); }

Upsample::Upsample(int channels, Rng& rng) {
  conv_ = &register_module("conv",
                           std::make_unique<Conv3d>(Conv3dOptions(channels, channels, 3).padding(1), rng));
}

Tensor Upsample::forward(const Tensor& x) const {
  // conv(upsample(x)) fused: the upsampled tensor is recomputed in backward, not kept
  const Conv3dOptions& o = conv_->options();
  return upsample_conv3d(x, conv_->weight, conv_->bias, o.stride(), o.padding());
}

AttentionBlock::AttentionBlock(int channels, int heads, int max_groups, Rng& rng)
    : channels_(channels), heads_(heads) {
  if (heads <= 0 || channels % heads != 0)
    throw std::invalid_argument("AttentionBlock: " + std::to_string(channels) + " channels are not divisible into " +
                                std::to_string(heads) + " heads");
  norm_ = &register_module("norm", std::make_unique<GroupNorm>(
                                       GroupNormOptions(norm_groups(channels, max_groups), channels)));
  qkv_ = &register_module("qkv", std::make_unique<Conv3d>(Conv3dOptions(channels, 3 * channels, 1), rng));
  proj_ = &register_module("proj", std::make_unique<Conv3d>(Conv3dOptions(channels, channels, 1), rng));
  proj_->zero_init();
}

Tensor AttentionBlock::forward(const Tensor& x) const {
  const int64_t c = channels_;
  const Tensor qkv = norm_conv(*norm_, *qkv_, x, false);  // (N, 3C, D, H, W)
  const Tensor a = attention3d(slice(qkv, 1, 0, c), slice(qkv, 1, c, 2 * c), slice(qkv, 1, 2 * c, 3 * c), heads_);
  return x + proj_->forward(a);
}

Tensor timestep_embedding(const Tensor& t, int dim) {
  if (t.dim() != 1 || dim <= 0 || dim % 2 != 0)
    throw std::invalid_argument("timestep_embedding: need t (N) and an even dim, got t " + t.shape().str() +
                                ", dim " + std::to_string(dim));
  const int64_t n = t.size(0), half = dim / 2;
  const std::vector<float> ts = t.to_vector();
  Tensor out = Tensor::empty({n, dim});  // (N, dim): [cos | sin]
  float* o = out.data();
  for (int64_t i = 0; i < n; ++i)
    for (int64_t j = 0; j < half; ++j) {
      const double freq = std::exp(-std::log(10000.0) * double(j) / double(half));
      const double arg = double(ts[i]) * freq;
      o[i * dim + j] = float(std::cos(arg));
      o[i * dim + half + j] = float(std::sin(arg));
    }
  return out;
}

TimeEmbedding::TimeEmbedding(int base_channels, int temb_channels, Rng& rng) : base_(base_channels) {
  lin1_ = &register_module("lin1", std::make_unique<Linear>(LinearOptions(base_channels, temb_channels), rng));
  lin2_ = &register_module("lin2", std::make_unique<Linear>(LinearOptions(temb_channels, temb_channels), rng));
}

Tensor TimeEmbedding::forward(const Tensor& t) const {
  return lin2_->forward(silu(lin1_->forward(timestep_embedding(t, base_))));
}

}  // namespace genudc::nn
