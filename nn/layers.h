// genudc nn layers: Conv3d, Linear, GroupNorm, with PyTorch's defaults and initialisation.
//
// Init (reset_parameters, drawn from the Rng passed to the constructor, weight first, then bias):
//   weight ~ kaiming_uniform(a = sqrt(5)) = U(-1/sqrt(fan_in), 1/sqrt(fan_in)),
//   bias   ~ U(-1/sqrt(fan_in), 1/sqrt(fan_in)),
// with fan_in = in_channels * K^3 (conv) or in_features (linear). GroupNorm: weight 1, bias 0.
#pragma once
#include "nn/module.h"

namespace genudc {
class Rng;
}

namespace genudc::nn {

// U(-bound, bound) in place; kaiming_uniform(a) bound = sqrt(6 / ((1 + a^2) fan_in)).
void uniform_(Tensor& t, float bound, Rng& rng);
float kaiming_uniform_bound(int64_t fan_in, float a);

struct Conv3dOptions {
  Conv3dOptions(int in_channels, int out_channels, int kernel_size)
      : in_channels_(in_channels), out_channels_(out_channels), kernel_size_(kernel_size) {}
  GENUDC_ARG(int, in_channels);
  GENUDC_ARG(int, out_channels);
  GENUDC_ARG(int, kernel_size);  // 1 or 3
  GENUDC_ARG(int, stride) = 1;   // 1 or 2
  GENUDC_ARG(int, padding) = 0;  // 0 or 1
  GENUDC_ARG(bool, bias) = true;
};

// x (N, Cin, D, H, W) -> (N, Cout, OD, OH, OW). Parameters: weight (Cout, Cin, K, K, K), bias (Cout).
class Conv3d : public Module {
 public:
  Conv3d(const Conv3dOptions& opt, Rng& rng);
  Tensor forward(const Tensor& x) const;
  void zero_init();  // weight and bias = 0 (the zero-initialised output convs)
  const Conv3dOptions& options() const { return opt_; }
  Tensor weight, bias;

 private:
  Conv3dOptions opt_;
};

struct LinearOptions {
  LinearOptions(int in_features, int out_features) : in_features_(in_features), out_features_(out_features) {}
  GENUDC_ARG(int, in_features);
  GENUDC_ARG(int, out_features);
  GENUDC_ARG(bool, bias) = true;
};

// x (..., IN) -> (..., OUT). Parameters: weight (OUT, IN), bias (OUT).
class Linear : public Module {
 public:
  Linear(const LinearOptions& opt, Rng& rng);
  Tensor forward(const Tensor& x) const;
  Tensor weight, bias;

 private:
  LinearOptions opt_;
};

struct GroupNormOptions {
  GroupNormOptions(int num_groups, int num_channels) : num_groups_(num_groups), num_channels_(num_channels) {}
  GENUDC_ARG(int, num_groups);
  GENUDC_ARG(int, num_channels);
  GENUDC_ARG(float, eps) = 1e-5f;
  GENUDC_ARG(bool, affine) = true;
};

// x (N, C, ...) -> same shape. Parameters (affine): weight (C) = 1, bias (C) = 0.
class GroupNorm : public Module {
 public:
  explicit GroupNorm(const GroupNormOptions& opt);
  Tensor forward(const Tensor& x) const;
  const GroupNormOptions& options() const { return opt_; }
  Tensor weight, bias;

 private:
  GroupNormOptions opt_;
};

// conv(silu(norm(x))) (silu) or conv(norm(x)) as one op (ops group_norm_conv3d): the normalised tensor
// is recomputed in backward instead of kept. Same values and gradients as the modules one after another.
Tensor norm_conv(const GroupNorm& norm, const Conv3d& conv, const Tensor& x, bool silu = true);
// res + norm_conv(norm, conv, x) as one op (ops group_norm_conv3d_add): the residual add without a pass of its
// own where the conv runs Winograd; the same values and gradients as the add after norm_conv.
Tensor norm_conv_add(const GroupNorm& norm, const Conv3d& conv, const Tensor& x, const Tensor& res);

}  // namespace genudc::nn
