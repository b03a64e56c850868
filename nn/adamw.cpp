#include "nn/adamw.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "nn/adamw_kernel.h"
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
// loops over chunks are schedule(dynamic): a preempted thread's chunks go to the others, kGrab chunks
// (2 MiB of each array) at a time. One chunk at a time, the two threads took alternate 64-KiB pieces of
// every array, and the passes ran below the bandwidth each thread gets on a contiguous range: 42M floats,
// 2 threads, SCHED_FIFO bursts, far state, the sum of squares 4.5 -> 2.3 ms, the AdamW + EMA update 15.4 ->
// 13.0 ms (8 at a time: 2.5, 13.3 ms; schedule(static) 2.4, 13.2; docs/kernels.md "Session 18: the weight
// packs and the optimizer passes").
constexpr int64_t kChunk = 16384;
constexpr int kGrab = 32;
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
#pragma omp parallel for schedule(dynamic, kGrab) firstprivate(span) if (total > kParallelFloats)
  for (int64_t c = 0; c < nc; ++c) fn(chunks[size_t(c)], c);
}

}  // namespace

void AdamW::step(float grad_scale, Ema* ema) {
  const profiler::OpScope prof("adamw");
  if (ema) ema->check_params(params_);
  ++step_;
  // Scalars as torch.optim.AdamW forms them (double), applied in float in the same operation order.
  const double lr = opt_.lr(), b1 = opt_.beta1(), b2 = opt_.beta2();
  AdamWScalars k;
  k.grad_scale = grad_scale;
  k.decay = float(1.0 - lr * opt_.weight_decay());
  k.beta1 = float(b1), k.one_minus_b1 = float(1.0 - b1);
  k.beta2 = float(b2), k.one_minus_b2 = float(1.0 - b2);
  k.bias2_sqrt = float(std::sqrt(1.0 - std::pow(b2, double(step_))));
  k.neg_step = float(-(lr / (1.0 - std::pow(b1, double(step_)))));
  k.eps = float(opt_.eps());
  if (ema) k.ema_decay = ema->decay();
  // Per parameter: its gradient (contiguous, or undefined: no AdamW update, as PyTorch; the EMA still
  // blends it) and the elements to visit.
  std::vector<Tensor> grads(params_.size());
  std::vector<int64_t> numels(params_.size());
  int64_t total = 0;
  for (size_t i = 0; i < params_.size(); ++i) {
    const Tensor g = params_[i].second.grad();
    if (g.defined()) grads[i] = g.contiguous();
    numels[i] = g.defined() || ema ? params_[i].second.numel() : 0;
    total += numels[i];
    // P, M, V, G read and P, M, V written, plus S read and written with the EMA (P read without a gradient)
    profiler::add_float_traffic(double(numels[i]) * (g.defined() ? (ema ? 9.0 : 7.0) : 3.0));
  }
  for_each_chunk(chunks_of(numels), total, "adamw", [&](const Chunk& c, int64_t) {
    const size_t t = size_t(c.tensor);
    float* P = params_[t].second.data() + c.lo;
    float* S = ema ? ema->shadow_[t].second.data() + c.lo : nullptr;
    if (!grads[t].defined()) return ema_blend(k.ema_decay, P, S, c.hi - c.lo);
    adamw_update(k, P, m_[t].data() + c.lo, v_[t].data() + c.lo, grads[t].data() + c.lo, S, c.hi - c.lo);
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

namespace {

// The defined gradients of `params`, made contiguous in place (so that scaling them reaches the
// parameters), and their sizes.
std::vector<Tensor> defined_grads(const std::vector<Tensor>& params, std::vector<int64_t>& numels, int64_t& total) {
  std::vector<Tensor> grads;
  total = 0;
  for (const Tensor& p : params) {
    Tensor g = p.grad();
    if (!g.defined()) continue;
    if (!g.is_contiguous()) {
      g = g.contiguous();
      Tensor(p).set_grad(g);
    }
    grads.push_back(g);
    total += numels.emplace_back(g.numel());
  }
  return grads;
}

}  // namespace

float grad_norm(const std::vector<Tensor>& params) {
  const profiler::OpScope prof("grad_norm");
  std::vector<int64_t> numels;
  int64_t total = 0;
  const std::vector<Tensor> grads = defined_grads(params, numels, total);
  const std::vector<Chunk> chunks = chunks_of(numels);
  std::vector<double> part(chunks.size());
  profiler::add_float_traffic(double(total));
  for_each_chunk(chunks, total, "grad_norm.sum", [&](const Chunk& k, int64_t c) {
    part[size_t(c)] = sum_squares(grads[size_t(k.tensor)].data() + k.lo, k.hi - k.lo);
  });
  double sq = 0;
  for (double s : part) sq += s;  // chunk order: the same bits for any thread count
  return float(std::sqrt(sq));
}

float clip_scale(float norm, float max_norm) {
  const float coef = max_norm / (norm + 1e-6f);
  return coef < 1.0f ? coef : 1.0f;
}

float clip_grad_norm(const std::vector<Tensor>& params, float max_norm) {
  const float norm = grad_norm(params);
  const float coef = clip_scale(norm, max_norm);
  if (coef == 1.0f) return norm;
  const profiler::OpScope prof("clip_grad_norm");
  std::vector<int64_t> numels;
  int64_t total = 0;
  std::vector<Tensor> grads = defined_grads(params, numels, total);
  profiler::add_float_traffic(2.0 * double(total));
  for_each_chunk(chunks_of(numels), total, "clip_grad_norm.scale", [&](const Chunk& k, int64_t) {
    float* G = grads[size_t(k.tensor)].data();
#pragma omp simd
    for (int64_t j = k.lo; j < k.hi; ++j) G[j] *= coef;
  });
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
  std::vector<int64_t> numels;
  int64_t total = 0;
  for (const auto& [name, p] : params) total += numels.emplace_back(p.numel());
  profiler::add_float_traffic(3.0 * double(total));
  for_each_chunk(chunks_of(numels), total, "ema", [&](const Chunk& k, int64_t) {
    const size_t t = size_t(k.tensor);
    ema_blend(decay_, params[t].second.data() + k.lo, shadow_[t].second.data() + k.lo, k.hi - k.lo);
  });
}

void Ema::check_params(const NamedTensors& params) const { check_matching(params, shadow_); }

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
