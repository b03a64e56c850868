// genudc optimiser pieces: AdamW (as torch.optim.AdamW), gradient clipping by global norm (as
// torch.nn.utils.clip_grad_norm_), and an EMA of the parameters with swap-in for sampling.
//
// AdamW step t (per parameter p with gradient g; parameters without a gradient are skipped, as in PyTorch):
//   p -= lr * weight_decay * p                          (decoupled decay)
//   m = b1 m + (1 - b1) g;  v = b2 v + (1 - b2) g^2
//   p -= lr / (1 - b1^t) * m / (sqrt(v / (1 - b2^t)) + eps)
// Each pass is one parallel loop over all parameters cut into fixed chunks of at most 16384 elements.
// A training step makes two: the gradient norm (grad_norm), then AdamW with the clipping scale and the
// EMA fused in (AdamW::step(scale, &ema), element-wise kernel nn/adamw_kernel.h). Deterministic: the
// element-wise updates are exact in any order, and the norm adds per-chunk partial sums in chunk
// order, so its bits do not depend on the thread count.
#pragma once
#include <array>
#include <cstdint>
#include <string>

#include "nn/module.h"

namespace genudc::nn {

// Hyper-parameters in double, as in PyTorch (the scalars are formed in double, then applied in float).
struct AdamWOptions {
  explicit AdamWOptions(double lr = 1e-3) : lr_(lr) {}
  GENUDC_ARG(double, lr);
  GENUDC_ARG(double, beta1) = 0.9;
  GENUDC_ARG(double, beta2) = 0.999;
  GENUDC_ARG(double, eps) = 1e-8;
  GENUDC_ARG(double, weight_decay) = 1e-2;
};

class Ema;

class AdamW {
 public:
  // params: usually module.named_parameters(); the names key the exported state.
  AdamW(NamedTensors params, const AdamWOptions& opt);
  // One update from the gradients times grad_scale (clip_scale; the gradients themselves are not
  // rewritten). With `ema` (over the same parameters: names and shapes checked, else
  // std::invalid_argument), its shadow blends in the updated parameters in the same pass: the same
  // bits as step() then ema->update(model).
  void step(float grad_scale = 1.0f, Ema* ema = nullptr);
  void zero_grad();  // drops the parameters' gradients
  void set_lr(double lr) { opt_.lr(lr); }  // per step, e.g. for warm-up
  double lr() const { return opt_.lr(); }
  const AdamWOptions& options() const { return opt_; }
  int64_t step_count() const { return step_; }

  // State for checkpoints: "m.<name>", "v.<name>" (same shapes as the parameters) and the step.
  NamedTensors state() const;
  // Restores the state; the tensors must be exactly those of state() (names and shapes), else throws
  // std::invalid_argument naming the tensor.
  void load_state(const NamedTensors& state, int64_t step);
  const NamedTensors& params() const { return params_; }

 private:
  NamedTensors params_;
  std::vector<Tensor> m_, v_;
  AdamWOptions opt_;
  int64_t step_ = 0;
};

// The global L2 norm of the defined gradients: squares summed in double per chunk (sum_squares,
// nn/adamw_kernel.h), the chunk sums added in order (the same bits for any thread count).
float grad_norm(const std::vector<Tensor>& params);
// The clipping factor for that norm: max_norm / (norm + 1e-6) when below 1, else 1.
float clip_scale(float norm, float max_norm);
// Scales all gradients by clip_scale(norm, max_norm) (when below 1); returns the norm before clipping.
float clip_grad_norm(const std::vector<Tensor>& params, float max_norm);

// Exponential moving average of a module's parameters: shadow = decay * shadow + (1 - decay) * p.
class Ema {
 public:
  Ema(const Module& model, float decay);  // shadow = current parameters
  void update(const Module& model);
  // Exchanges the module's parameter values with the shadow (call twice to restore).
  void swap(Module& model);
  float decay() const { return decay_; }
  const NamedTensors& shadow() const { return shadow_; }  // names = the module's parameter names
  void load_shadow(const NamedTensors& shadow);            // exact names and shapes, else throws
  void check_params(const NamedTensors& params) const;      // the shadow's names and shapes, else throws

 private:
  friend class AdamW;  // AdamW::step blends the shadow in its own pass
  float decay_;
  NamedTensors shadow_;
};

// Swaps the EMA weights in for a scope (sampling), and back out at its end.
class EmaScope {
 public:
  EmaScope(Ema& ema, Module& model) : ema_(ema), model_(model) { ema_.swap(model_); }
  ~EmaScope() { ema_.swap(model_); }
  EmaScope(const EmaScope&) = delete;
  EmaScope& operator=(const EmaScope&) = delete;

 private:
  Ema& ema_;
  Module& model_;
};

}  // namespace genudc::nn
