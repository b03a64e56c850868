#include "train/optim_step.h"

#include <cmath>
#include <limits>

namespace genudc {

float warmup_lr(const StageConfig& s, int64_t step) {
  if (s.warmup_steps <= 0 || step + 1 >= s.warmup_steps) return s.lr;
  return s.lr * float(step + 1) / float(s.warmup_steps);
}

void optimisation_step(Stage& stage, nn::AdamW& optim, const std::vector<Tensor>& params, const StageConfig& sc,
                       int64_t step, Rng& rng, LossRow& row) {
  optim.set_lr(row.lr);
  optim.zero_grad();
  Tensor loss = stage.loss(step, rng, row.extra);
  row.loss = loss.item();
  if (!std::isfinite(row.loss)) return;
  loss.backward();
  row.grad_norm = nn::clip_grad_norm(params, sc.grad_clip > 0 ? sc.grad_clip : std::numeric_limits<float>::max());
  optim.step();
  if (nn::Ema* ema = stage.ema()) ema->update(stage.model());
}

}  // namespace genudc
