// genudc nn blocks: the pieces of the VAE and of both U-Nets (ADM / LDM style, 3D).
//
//   ResBlock        x -> GN-SiLU -> conv3 -> (+ Linear(SiLU(temb)) per channel) -> GN-SiLU -> conv3 -> + skip(x)
//                   skip = 1x1x1 conv when in != out channels, else identity.
//   Downsample      conv 3, stride 2, padding 1: (N, C, D, H, W) -> (N, C, D/2, H/2, W/2)
//   Upsample        nearest x2 then conv 3, padding 1: (N, C, D, H, W) -> (N, C, 2D, 2H, 2W)
//   AttentionBlock  x + proj(attention3d(q, k, v)), [q, k, v] = qkv(GN(x)) (1x1 convs; proj zero-init)
//   TimeEmbedding   t (N) -> sinusoidal (N, base) -> Linear -> SiLU -> Linear -> (N, temb)
//
// Parameter names (the checkpoint and golden-fixture keys) are the member names below.
#pragma once
#include "nn/layers.h"

namespace genudc::nn {

struct ResBlockOptions {
  ResBlockOptions(int in_channels, int out_channels) : in_channels_(in_channels), out_channels_(out_channels) {}
  GENUDC_ARG(int, in_channels);
  GENUDC_ARG(int, out_channels);
  GENUDC_ARG(int, temb_channels) = 0;     // 0: no time embedding
  GENUDC_ARG(int, max_groups) = 32;       // GroupNorm groups = norm_groups(C, max_groups)
  GENUDC_ARG(bool, zero_init_out) = false;  // conv2 = 0 at init (ADM): the block starts as its skip
};

// Parameters: norm1, conv1, temb_proj (if temb_channels > 0), norm2, conv2, skip (if in != out).
class ResBlock : public Module {
 public:
  ResBlock(const ResBlockOptions& opt, Rng& rng);
  // x (N, Cin, D, H, W), temb (N, temb_channels) or undefined -> (N, Cout, D, H, W)
  Tensor forward(const Tensor& x, const Tensor& temb = Tensor()) const;

 private:
  GroupNorm* norm1_;
  Conv3d* conv1_;
  Linear* temb_proj_ = nullptr;
  GroupNorm* norm2_;
  Conv3d* conv2_;
  Conv3d* skip_ = nullptr;
};

// Parameters: conv.
class Downsample : public Module {
 public:
  Downsample(int channels, Rng& rng);
  Tensor forward(const Tensor& x) const;  // (N, C, D, H, W) -> (N, C, D/2, H/2, W/2)

 private:
  Conv3d* conv_;
};

// Parameters: conv.
class Upsample : public Module {
 public:
  Upsample(int channels, Rng& rng);
  Tensor forward(const Tensor& x) const;  // (N, C, D, H, W) -> (N, C, 2D, 2H, 2W)

 private:
  Conv3d* conv_;
};

// Parameters: norm, qkv (C -> 3C, channels [0,C) = q, [C,2C) = k, [2C,3C) = v), proj (zero-init).
class AttentionBlock : public Module {
 public:
  AttentionBlock(int channels, int heads, int max_groups, Rng& rng);
  Tensor forward(const Tensor& x) const;  // (N, C, D, H, W) -> same

 private:
  int channels_, heads_;
  GroupNorm* norm_;
  Conv3d* qkv_;
  Conv3d* proj_;
};

// Sinusoidal embedding of (float) timesteps, ADM convention: half = dim / 2,
// freq_i = exp(-ln(10000) * i / half), out = [cos(t * freq), sin(t * freq)]. t (N) -> (N, dim), dim even.
// No autograd (timesteps are data).
Tensor timestep_embedding(const Tensor& t, int dim);

// Parameters: lin1 (base -> temb), lin2 (temb -> temb).
class TimeEmbedding : public Module {
 public:
  TimeEmbedding(int base_channels, int temb_channels, Rng& rng);
  Tensor forward(const Tensor& t) const;  // t (N) -> (N, temb_channels)
  int base_channels() const { return base_; }

 private:
  int base_;
  Linear* lin1_;
  Linear* lin2_;
};

}  // namespace genudc::nn
