#include "nn/layers.h"

#include <cmath>
#include <stdexcept>

#include "tensor/ops.h"
#include "tensor/rng.h"

namespace genudc::nn {

void uniform_(Tensor& t, float bound, Rng& rng) {
  float* p = t.data();
  for (int64_t i = 0; i < t.numel(); ++i) p[i] = rng.uniform(-bound, bound);
}

float kaiming_uniform_bound(int64_t fan_in, float a) {
  const double gain = std::sqrt(2.0 / (1.0 + double(a) * a));
  return float(gain * std::sqrt(3.0 / double(fan_in)));
}

static const float kSqrt5 = std::sqrt(5.0f);

Conv3d::Conv3d(const Conv3dOptions& opt, Rng& rng) : opt_(opt) {
  const int k = opt.kernel_size();
  if (opt.in_channels() <= 0 || opt.out_channels() <= 0 || (k != 1 && k != 3) ||
      (opt.stride() != 1 && opt.stride() != 2) || (opt.padding() != 0 && opt.padding() != 1))
    throw std::invalid_argument("Conv3d: need channels > 0, kernel 1|3, stride 1|2, padding 0|1");
  const int64_t fan_in = int64_t(opt.in_channels()) * k * k * k;
  Tensor w = Tensor::empty({opt.out_channels(), opt.in_channels(), k, k, k});
  uniform_(w, kaiming_uniform_bound(fan_in, kSqrt5), rng);
  weight = register_parameter("weight", w);
  if (opt.bias()) {
    Tensor b = Tensor::empty({opt.out_channels()});
    uniform_(b, 1.0f / std::sqrt(float(fan_in)), rng);
    bias = register_parameter("bias", b);
  }
}

Tensor Conv3d::forward(const Tensor& x) const {
  return conv3d(x, weight, bias, opt_.stride(), opt_.padding());
}

void Conv3d::zero_init() {
  weight.fill_(0.0f);
  if (bias.defined()) bias.fill_(0.0f);
}

Linear::Linear(const LinearOptions& opt, Rng& rng) : opt_(opt) {
  if (opt.in_features() <= 0 || opt.out_features() <= 0)
    throw std::invalid_argument("Linear: features must be positive");
  Tensor w = Tensor::empty({opt.out_features(), opt.in_features()});
  uniform_(w, kaiming_uniform_bound(opt.in_features(), kSqrt5), rng);
  weight = register_parameter("weight", w);
  if (opt.bias()) {
    Tensor b = Tensor::empty({opt.out_features()});
    uniform_(b, 1.0f / std::sqrt(float(opt.in_features())), rng);
    bias = register_parameter("bias", b);
  }
}

Tensor Linear::forward(const Tensor& x) const { return linear(x, weight, bias); }

GroupNorm::GroupNorm(const GroupNormOptions& opt) : opt_(opt) {
  if (opt.num_groups() <= 0 || opt.num_channels() % opt.num_groups() != 0)
    throw std::invalid_argument("GroupNorm: " + std::to_string(opt.num_channels()) +
                                " channels are not divisible into " + std::to_string(opt.num_groups()) + " groups");
  if (opt.affine()) {
    weight = register_parameter("weight", Tensor::ones({opt.num_channels()}));
    bias = register_parameter("bias", Tensor::zeros({opt.num_channels()}));
  }
}

Tensor GroupNorm::forward(const Tensor& x) const {
  return group_norm(x, opt_.num_groups(), weight, bias, opt_.eps());
}

static NormConvOptions norm_conv_options(const GroupNorm& norm, const Conv3d& conv, bool silu) {
  NormConvOptions o;
  o.groups = norm.options().num_groups();
  o.eps = norm.options().eps();
  o.silu = silu;
  o.stride = conv.options().stride();
  o.padding = conv.options().padding();
  return o;
}

Tensor norm_conv(const GroupNorm& norm, const Conv3d& conv, const Tensor& x, bool silu) {
  return group_norm_conv3d(x, norm.weight, norm.bias, conv.weight, conv.bias, norm_conv_options(norm, conv, silu));
}

Tensor norm_conv_add(const GroupNorm& norm, const Conv3d& conv, const Tensor& x, const Tensor& res) {
  return group_norm_conv3d_add(x, norm.weight, norm.bias, conv.weight, conv.bias, norm_conv_options(norm, conv, true),
                               res);
}

}  // namespace genudc::nn
