#include "train/optim_step.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

#include "tensor/autograd.h"
#include "tensor/distributed.h"
#include "tensor/ops.h"
#include "tensor/profiler.h"

namespace genudc {

float warmup_lr(const StageConfig& s, int64_t step) {
  if (s.warmup_steps <= 0 || step + 1 >= s.warmup_steps) return s.lr;
  return s.lr * float(step + 1) / float(s.warmup_steps);
}

void check_shards(const std::string& stage, const StageConfig& sc) {
  if (sc.shards < 1 || sc.shards > sc.batch_size)
    throw std::invalid_argument("train." + stage + ".shards must be in [1, batch_size " + std::to_string(sc.batch_size) +
                                "], got " + std::to_string(sc.shards));
  if (dist::size() > sc.shards)
    throw std::invalid_argument(std::to_string(dist::size()) + " ranks, but train." + stage + ".shards is " +
                                std::to_string(sc.shards) + ": set shards >= the number of ranks in the config");
}

int64_t reduced_floats(const std::vector<Tensor>& params, int extras) {
  int64_t n = 1 + extras;
  for (const Tensor& p : params) n += p.numel();
  return n;
}

namespace {

uint64_t shard_seed(const StageConfig& sc, int64_t step, int shard) {
  return loop_rng_seed(sc) + 0x9E3779B97F4A7C15ULL * uint64_t(step * sc.shards + shard + 1);
}

// The update's loss (row.loss, row.extra) and gradient (into the parameters' grads) with K > 1 shards,
// summed in buckets (train/grad_buckets.h).
void sharded_gradient(Stage& stage, const std::vector<Tensor>& params, const StageConfig& sc, int64_t step,
                      const ReduceOptions& reduce, LossRow& row) {
  const int K = sc.shards, B = sc.batch_size;
  const dist::Range mine = dist::my_share(K);
  GradBuckets buckets(params, K, reduce);
  for (int64_t k = mine.first; k < mine.last; ++k) {
    for (const Tensor& p : params) Tensor(p).zero_grad();
    const dist::Range part = dist::share(B, int(k), K);
    const float w = float(part.size()) / float(B);
    Rng rng(shard_seed(sc, step, int(k)));
    std::vector<float> extra;
    Tensor loss = stage.loss(step, int(part.first), int(part.last), rng, extra) * w;
    const LeafFinalHook hook = buckets.begin_shard(k - mine.first);
    run_backward(loss, Tensor::full(loss.shape(), 1.0f), hook);
    std::vector<float> tail = {loss.item()};
    for (float e : extra) tail.push_back(w * e);
    buckets.end_shard(std::move(tail));
  }
  const std::vector<float> total = buckets.finish();
  row.loss = total[0];
  row.extra.assign(total.begin() + 1, total.end());
}

}  // namespace

void optimisation_step(Stage& stage, nn::AdamW& optim, const std::vector<Tensor>& params, const StageConfig& sc,
                       int64_t step, Rng& rng, LossRow& row, const ReduceOptions& reduce) {
  const profiler::GroupScope group("train step", profiler::Phase::forward);  // its own time: module glue
  optim.set_lr(row.lr);
  optim.zero_grad();
  if (sc.shards > 1) {
    sharded_gradient(stage, params, sc, step, reduce, row);
    if (!std::isfinite(row.loss)) return;
  } else {
    Tensor loss = stage.loss(step, 0, sc.batch_size, rng, row.extra);
    row.loss = loss.item();
    if (!std::isfinite(row.loss)) return;
    loss.backward();
  }
  const profiler::GroupScope optimizer("optimizer", profiler::Phase::optimizer);
  // two passes over the parameters: the norm, then AdamW with the clipping and the EMA fused in
  row.grad_norm = nn::grad_norm(params);
  optim.step(nn::clip_scale(row.grad_norm, sc.grad_clip > 0 ? sc.grad_clip : std::numeric_limits<float>::max()),
             stage.ema());
}

}  // namespace genudc
