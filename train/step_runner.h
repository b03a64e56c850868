// Optimisation steps of one stage outside a run folder, for `genudc bench train`: the same update as
// train_stage (train/optim_step.h: forward, backward, clipping, AdamW, EMA) on all of `data` with the
// config's batch; the diffusion stage trains on random latents of the config's latent shape (no VAE needed).
#pragma once
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "train/dataset.h"
#include "train/grad_buckets.h"
#include "train/run_config.h"

namespace genudc {

class StepRunner {
 public:
  StepRunner(const std::string& stage, const RunConfig& cfg, const std::vector<UdcGrid>& data,
             const ReduceOptions& reduce = {});
  ~StepRunner();
  float step();  // returns the loss
  int64_t parameter_count() const;
  int64_t reduced_bytes() const;  // bytes summed over the ranks per update with shards > 1 (train/optim_step.h)
  int64_t buckets() const;        // gradient buckets of that sum (train/grad_buckets.h)

 private:
  struct State;
  std::unique_ptr<State> state_;
};

}  // namespace genudc
