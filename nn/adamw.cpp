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

namespace {

// Every parameter cut into pieces of at most kChunk elements, in parameter order. The partition
// depends on the shapes only (not on the thread count), so per-chunk partial sums combined in chunk
// order give the same bits for any number of threads; element-wise passes are exact anyway. The
// loops over chunks are schedule(dynamic): a preempted thread's chunks go to the others.
constexpr int64_t kChunk = 16384;
struct Chunk {
  int tensor;
  int64_t lo, hi;
};
std::vector<Chunk> chunks_of(const std::vector<int64_t>& numels) {
  std::vector<Chunk> out;
  for (size_t t = 0; t < numels.size(); ++t)
    for (int64_t lo = 0; lo < numels[t]; lo += kChunk) out.push_back({int(t), lo, std::min(numels[t], lo + kChunk)});
  return out;
}

// Below this many elements in all, a pass runs on one thread (one wake-up costs more than the work).
constexpr int64_t kParallelFloats = 65536;

// fn(chunk, index) for every chunk, as one parallel pass (profiler span `region` per thread).
template <class Fn>
void for_each_chunk(const std::vector<Chunk>& chunks, int64_t total, const char* region, Fn&& fn) {
  profiler::Region span(region);
  const int64_t nc = int64_t(chunks.size());
#pragma omp parallel for schedule(dynamic) firstprivate(span) if (total > kParallelFloats)
  for (int64_t c = 0; c < nc; ++c) fn(chunks[size_t(c)], c);
}

}  // namespace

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
  // Per parameter: its gradient (contiguous, or undefined: no update, as PyTorch) and size.
  std::vector<Tensor> grads(params_.size());
  std::vector<int64_t> numels(params_.size());
  int64_t total = 0;
  for (size_t i = 0; i < params_.size(); ++i) {
    const Tensor g = params_[i].second.grad();
    if (g.defined()) grads[i] = g.contiguous();
    numels[i] = g.defined() ? params_[i].second.numel() : 0;
    total += numels[i];
    profiler::add_float_traffic(7.0 * double(numels[i]));  // P, M, V, G read; P, M, V written
  }
  for_each_chunk(chunks_of(numels), total, "adamw", [&](const Chunk& k, int64_t) {
    float* P = params_[size_t(k.tensor)].second.data();
    float* M = m_[size_t(k.tensor)].data();
    float* V = v_[size_t(k.tensor)].data();
    const float* G = grads[size_t(k.tensor)].data();
#pragma omp simd
    for (int64_t j = k.lo; j < k.hi; ++j) {
      P[j] *= decay;                                     // param.mul_(1 - lr * wd)
      M[j] = M[j] * beta1 + one_minus_b1 * G[j];         // exp_avg.mul_(b1).add_(g, alpha=1-b1)
      V[j] = V[j] * beta2 + one_minus_b2 * G[j] * G[j];  // exp_avg_sq.mul_(b2).addcmul_(g, g, value=1-b2)
      const float denom = std::sqrt(V[j]) / bias2_sqrt + eps;
      P[j] = P[j] + neg_step_size * M[j] / denom;  // param.addcdiv_(exp_avg, denom, value=-step_size)
    }
  });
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
  std::vector<Tensor> grads;
  for (const Tensor& p : params) {
    Tensor g = p.grad();
    if (!g.defined()) continue;
    if (!g.is_contiguous()) {  // made contiguous in place, so that the scaling below reaches it
      g = g.contiguous();
      Tensor(p).set_grad(g);
    }
    grads.push_back(g);
  }
  std::vector<int64_t> numels;
  int64_t total = 0;
  for (const Tensor& g : grads) total += numels.emplace_back(g.numel());
  const std::vector<Chunk> chunks = chunks_of(numels);
  std::vector<double> part(chunks.size());
  profiler::add_float_traffic(double(total));
  for_each_chunk(chunks, total, "clip_grad_norm.sum", [&](const Chunk& k, int64_t c) {
    const float* G = grads[size_t(k.tensor)].data();
    double s = 0;
#pragma omp simd reduction(+ : s)
    for (int64_t j = k.lo; j < k.hi; ++j) s += double(G[j]) * G[j];
    part[size_t(c)] = s;
  });
  double sq = 0;
  for (double s : part) sq += s;  // chunk order: the same bits for any thread count
  const float norm = float(std::sqrt(sq));
  const float coef = max_norm / (norm + 1e-6f);
  if (coef < 1.0f) {
    profiler::add_float_traffic(2.0 * double(total));
    for_each_chunk(chunks, total, "clip_grad_norm.scale", [&](const Chunk& k, int64_t) {
      float* G = grads[size_t(k.tensor)].data();
#pragma omp simd
      for (int64_t j = k.lo; j < k.hi; ++j) G[j] *= coef;
    });
  }
  return norm;
}

Ema::Ema(const Module& model, float decay) : decay_(decay) {
  if (!(decay >= 0 && decay <= 1)) throw std::invalid_argument("Ema: decay must be in [0, 1]");
  for (auto& [name, p] : model.named_parameters()) shadow_.emplace_back(name, p.clone());
}

// Throws unless `params` has the shadow's names and shapes, in its order.
static void check_matching(const NamedTensors& params, const NamedTensors& shadow) {
  if (params.size() != shadow.size())
    throw std::invalid_argument("Ema: " + std::to_string(params.size()) + " parameters, the EMA has " +
                                std::to_string(shadow.size()));
  for (size_t i = 0; i < params.size(); ++i) {
    if (params[i].first != shadow[i].first)
      throw std::invalid_argument("Ema: parameter '" + params[i].first + "', expected '" + shadow[i].first + "'");
    check_same_shape("Ema '" + params[i].first + "'", params[i].second.shape(), shadow[i].second.shape());
  }
}

// The module's parameters, checked against the shadow's names and shapes.
static NamedTensors matching_params(const Module& model, const NamedTensors& shadow) {
  NamedTensors params = model.named_parameters();
  check_matching(params, shadow);
  return params;
}

void Ema::update(const Module& model) {
  const profiler::OpScope prof("ema");
  const NamedTensors params = matching_params(model, shadow_);
  const float d = decay_;
  std::vector<int64_t> numels;
  int64_t total = 0;
  for (const auto& [name, p] : params) total += numels.emplace_back(p.numel());
  profiler::add_float_traffic(3.0 * double(total));
  for_each_chunk(chunks_of(numels), total, "ema", [&](const Chunk& k, int64_t) {
    const float* P = params[size_t(k.tensor)].second.data();
    float* S = shadow_[size_t(k.tensor)].second.data();
#pragma omp simd
    for (int64_t j = k.lo; j < k.hi; ++j) S[j] = d * S[j] + (1.0f - d) * P[j];
  });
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
