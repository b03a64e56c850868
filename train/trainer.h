// The training loop of one stage (the stages: train/stage.h).
//
// AdamW with linear warm-up then a constant lr, gradient clipping by global norm (train/optim_step.h),
// a progress bar (loss, steps/s, ETA), RUN_DIR/<stage>_loss.csv with every step, and RUN_DIR/<stage>.ckpt
// written atomically every checkpoint_every steps and at the end, holding the weights, the AdamW state,
// the EMA, the step, the Rng state and the loss log (train/run_folder.h, train/loss_log.h). `resume`
// continues from the checkpoint and gives the same losses, bit for bit, as an uninterrupted run on the
// same thread count and precision: the data order is a pure function of the step (train/dataset.h) and
// everything else that evolves is in the checkpoint.
#pragma once
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "train/dataset.h"
#include "train/latent_stats.h"
#include "train/loss_log.h"
#include "train/optim_step.h"
#include "train/run_config.h"
#include "train/run_folder.h"

namespace genudc {

struct TrainOptions {
  std::string run_dir;
  int64_t steps = -1;     // total steps of the stage; -1 = the config's
  bool resume = false;    // continue from RUN_DIR/<stage>.ckpt
  bool progress = true;   // progress bar on stderr
  ReduceOptions reduce;   // how gradients travel between ranks (no effect on the result)
  std::optional<Precision> precision;  // overrides the stage config's precision (`--precision`)
};

struct TrainResult {
  std::string stage;
  int64_t start_step = 0, steps = 0;  // resumed from start_step, ran to steps
  double seconds = 0;                 // wall time of this invocation
  std::vector<LossRow> log;           // the whole log, resumed part included
  std::string checkpoint;             // path
  Precision precision = Precision::fp32;  // what ran (fp32 where bf16 was asked for without AVX512-BF16)
};

// Trains `stage` ("vae", "diffusion", "refiner") on `data` (all shapes; the config's split decides
// which are trained on). Writes RUN_DIR/config.json on first use and refuses a different config later.
TrainResult train_stage(const std::string& stage, const RunConfig& cfg, const std::vector<UdcGrid>& data,
                        const TrainOptions& opt);

}  // namespace genudc
