// One optimisation update of a training stage, shared by the training loop (train/trainer.h) and the
// benchmark's StepRunner (train/step_runner.h): AdamW with linear warm-up then a constant lr, gradient
// clipping by global norm, the EMA of the weights where the stage keeps one.
#pragma once
#include <cstdint>
#include <vector>

#include "nn/adamw.h"
#include "tensor/rng.h"
#include "train/loss_log.h"
#include "train/run_config.h"
#include "train/stage.h"

namespace genudc {

// Learning rate at update `step` (0-based): lr * min(1, (step + 1) / warmup).
float warmup_lr(const StageConfig& s, int64_t step);

// Update `step` (0-based): loss, backward, clipping (the norm is always measured), AdamW, EMA. Fills
// row.loss, row.grad_norm and the extras; row.lr must be set. A non-finite loss skips the update.
void optimisation_step(Stage& stage, nn::AdamW& optim, const std::vector<Tensor>& params, const StageConfig& sc,
                       int64_t step, Rng& rng, LossRow& row);

}  // namespace genudc
