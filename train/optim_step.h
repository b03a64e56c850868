// One optimisation update of a training stage, shared by the training loop (train/trainer.h) and the
// benchmark's StepRunner (train/step_runner.h): AdamW with linear warm-up then a constant lr, gradient
// clipping by global norm, the EMA of the weights where the stage keeps one.
//
// Data parallelism (docs/distributed.md). With sc.shards = K > 1 the global batch of B samples is cut
// into K contiguous shards (shard k = samples [k B / K, (k + 1) B / K)), the processes (mpirun -np N,
// N <= K) take contiguous runs of shards (tensor/distributed.h share). Shard k's loss is its mean
// weighted by its share of the batch (n_k / B), its noise comes from an Rng seeded by (seed, step, k),
// and the gradient, loss and extras of the update are the shard values summed element by element in
// shard order, in buckets overlapped with the backward pass (train/grad_buckets.h). Nothing depends on N, so N ranks give the same floats as one
// process, bit for bit. K = 1 is the original single-process update (the whole batch at once, the
// noise from the loop Rng).
#pragma once
#include <cstdint>
#include <vector>

#include "nn/adamw.h"
#include "tensor/rng.h"
#include "train/grad_buckets.h"
#include "train/loss_log.h"
#include "train/run_config.h"
#include "train/stage.h"

namespace genudc {

// Learning rate at update `step` (0-based): lr * min(1, (step + 1) / warmup).
float warmup_lr(const StageConfig& s, int64_t step);

// Update `step` (0-based): loss, backward, clipping (the norm is always measured), AdamW, EMA. Fills
// row.loss, row.grad_norm and the extras; row.lr must be set. A non-finite loss skips the update.
// With sc.shards > 1 every rank must call it (it is a collective); `reduce` says how the gradients
// travel (not what they are: the result does not depend on it).
void optimisation_step(Stage& stage, nn::AdamW& optim, const std::vector<Tensor>& params, const StageConfig& sc,
                       int64_t step, Rng& rng, LossRow& row, const ReduceOptions& reduce = {});

// std::invalid_argument unless 1 <= shards <= batch_size and the stage can run on dist::size() ranks
// (shards >= ranks).
void check_shards(const std::string& stage, const StageConfig& sc);

// Floats all-reduced per update: the gradients plus the loss and its extras.
int64_t reduced_floats(const std::vector<Tensor>& params, int extras);

}  // namespace genudc
