#include "nn/adamw.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "tensor/profiler.h"

namespace genudc::nn {

AdamW::AdamW(NamedTensors params, const AdamWOptions& opt) : params_(std::move(params)), opt_(opt) {
  if (!(opt.lr() >= 0) || !(opt.eps() >= 0) || !(opt.weight_decay() >= 0) || !(opt.beta1() >= 0 && opt.beta1() < 1) ||
      !(opt.beta2() >= 0 && opt.beta2() < 1))
    throw std::invalid_argument("AdamW: need lr, eps, weight_decay >= 0 and betas in [0, 1)");
  for (auto& [name, p] : params_) {
    if (!p.is_contiguous()) throw std::invalid_argument("AdamW: parameter '" + name + "' is not contiguous");
    m_.push_back(Tensor::zeros(p.shape()));
    v_.push_back(Tensor::zeros(p.shape()));
  }
}

void AdamW::step() {
  const profiler::OpScope prof("adamw");
  ++step_;
  // Scalars as torch.optim.AdamW forms them (double), applied in float in the same operation order.
  const double lr = opt_.lr(), b1 = opt_.beta1(), b2 = opt_.beta2();
  const float decay = float(1.0 - lr * opt_.weight_decay());
  const float beta1 = float(b1), one_minus_b1 = float(1.0 - b1);
  const float beta2 = float(b2), one_minus_b2 = float(1.0 - b2);
  const double bias1 = 1.0 - std::pow(b1, double(step_));
  const float bias2_sqrt = float(std::sqrt(1.0 - std::pow(b2, double(step_))));
  const float neg_step_size = float(-(lr / bias1));
  const float eps = float(opt_.eps());
  for (size_t i = 0; i < params_.size(); ++i) {
    Tensor& p = params_[i].second;
    const Tensor g = p.grad();
    if (!g.defined()) continue;  // as PyTorch: no gradient, no update
    const Tensor gc = g.contiguous();
    float* P = p.data();
    float* M = m_[i].data();
    float* V = v_[i].data();
    const float* G = gc.data();
    const int64_t n = p.numel();
    profiler::add_float_traffic(7.0 * double(n));  // P, M, V, G read; P, M, V written
#pragma omp parallel for simd schedule(static) if (n > 65536)
    for (int64_t j = 0; j < n; ++j) {
      P[j] *= decay;                                   // param.mul_(1 - lr * wd)
      M[j] = M[j] * beta1 + one_minus_b1 * G[j];       // exp_avg.mul_(b1).add_(g, alpha=1-b1)
      V[j] = V[j] * beta2 + one_minus_b2 * G[j] * G[j];  // exp_avg_sq.mul_(b2).addcmul_(g, g, value=1-b2)
      const float denom = std::sqrt(V[j]) / bias2_sqrt + eps;
      P[j] = P[j] + neg_step_size * M[j] / denom;     // param.addcdiv_(exp_avg, denom, value=-step_size)
    }
  }
}

void AdamW::zero_grad() {
  for (auto& [name, p] : params_) p.zero_grad();
}

NamedTensors AdamW::state() const {
  NamedTensors out;
  for (size_t i = 0; i < params_.size(); ++i) out.emplace_back("m." + params_[i].first, m_[i]);
  for (size_t i = 0; i < params_.size(); ++i) out.emplace_back("v." + params_[i].first, v_[i]);
  return out;
}

void AdamW::load_state(const NamedTensors& state, int64_t step) {
  const NamedTensors mine = this->state();
  if (state.size() != mine.size())
    throw std::invalid_argument("AdamW state: " + std::to_string(state.size()) + " tensors, expected " +
                                std::to_string(mine.size()));
  for (size_t i = 0; i < mine.size(); ++i) {
    if (state[i].first != mine[i].first)
      throw std::invalid_argument("AdamW state: tensor '" + state[i].first + "', expected '" + mine[i].first + "'");
    check_same_shape("AdamW state '" + mine[i].first + "'", state[i].second.shape(), mine[i].second.shape());
  }
  if (step < 0) throw std::invalid_argument("AdamW state: negative step");
  for (size_t i = 0; i < mine.size(); ++i) {
    Tensor dst = mine[i].second;
    dst.copy_(state[i].second);
  }
  step_ = step;
}

float clip_grad_norm(const std::vector<Tensor>& params, float max_norm) {
  const profiler::OpScope prof("clip_grad_norm");
  double sq = 0;
  for (const Tensor& p : params) {
    const Tensor g = p.grad();
    if (!g.defined()) continue;
    const Tensor gc = g.contiguous();
    const float* G = gc.data();
    profiler::add_float_traffic(double(gc.numel()));
    for (int64_t j = 0; j < gc.numel(); ++j) sq += double(G[j]) * G[j];
  }
  const float norm = float(std::sqrt(sq));
  const float coef = max_norm / (norm + 1e-6f);
  if (coef < 1.0f)
    for (const Tensor& p : params) {
      Tensor g = p.grad();
      if (!g.defined()) continue;
      if (!g.is_contiguous()) {
        g = g.contiguous();
        Tensor(p).set_grad(g);
      }
      float* G = g.data();
      profiler::add_float_traffic(2.0 * double(g.numel()));
      for (int64_t j = 0; j < g.numel(); ++j) G[j] *= coef;
    }
  return norm;
}

Ema::Ema(const Module& model, float decay) : decay_(decay) {
  if (!(decay >= 0 && decay <= 1)) throw std::invalid_argument("Ema: decay must be in [0, 1]");
  for (auto& [name, p] : model.named_parameters()) shadow_.emplace_back(name, p.clone());
}

// The module's parameters, checked against the shadow's names and shapes.
static NamedTensors matching_params(const Module& model, const NamedTensors& shadow) {
  NamedTensors params = model.named_parameters();
  if (params.size() != shadow.size())
    throw std::invalid_argument("Ema: the module has " + std::to_string(params.size()) + " parameters, the EMA " +
                                std::to_string(shadow.size()));
  for (size_t i = 0; i < params.size(); ++i) {
    if (params[i].first != shadow[i].first)
      throw std::invalid_argument("Ema: parameter '" + params[i].first + "', expected '" + shadow[i].first + "'");
    check_same_shape("Ema '" + params[i].first + "'", params[i].second.shape(), shadow[i].second.shape());
  }
  return params;
}

void Ema::update(const Module& model) {
  const profiler::OpScope prof("ema");
  const NamedTensors params = matching_params(model, shadow_);
  const float d = decay_;
  for (size_t i = 0; i < params.size(); ++i) {
    const float* P = params[i].second.data();
    float* S = shadow_[i].second.data();
    const int64_t n = params[i].second.numel();
    profiler::add_float_traffic(3.0 * double(n));
#pragma omp parallel for simd schedule(static) if (n > 65536)
    for (int64_t j = 0; j < n; ++j) S[j] = d * S[j] + (1.0f - d) * P[j];
  }
}

void Ema::swap(Module& model) {
  NamedTensors params = matching_params(model, shadow_);
  for (size_t i = 0; i < params.size(); ++i) {
    float* P = params[i].second.data();
    std::swap_ranges(P, P + params[i].second.numel(), shadow_[i].second.data());
  }
}

void Ema::load_shadow(const NamedTensors& shadow) {
  if (shadow.size() != shadow_.size())
    throw std::invalid_argument("Ema: " + std::to_string(shadow.size()) + " tensors, expected " +
                                std::to_string(shadow_.size()));
  for (size_t i = 0; i < shadow.size(); ++i) {
    if (shadow[i].first != shadow_[i].first)
      throw std::invalid_argument("Ema: tensor '" + shadow[i].first + "', expected '" + shadow_[i].first + "'");
    check_same_shape("Ema '" + shadow[i].first + "'", shadow[i].second.shape(), shadow_[i].second.shape());
  }
  for (size_t i = 0; i < shadow.size(); ++i) shadow_[i].second.copy_(shadow[i].second);
}

}  // namespace genudc::nn
