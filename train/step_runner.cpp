#include "train/step_runner.h"

#include <algorithm>

#include "train/optim_step.h"
#include "train/stage.h"

namespace genudc {

struct StepRunner::State {
  State(const std::string& name, const RunConfig& c, const std::vector<UdcGrid>& data, const ReduceOptions& r)
      : stage_name(name),
        cfg(c), sc(c.stage(name)), reduce(r), init(sc.seed), rng(loop_rng_seed(sc)) {
    split.train.resize(data.size());
    for (size_t i = 0; i < data.size(); ++i) split.train[i] = int(i);
    auto random_latents = [&] {
      std::vector<int64_t> dims = cfg.model.latent_shape().vec();
      dims.insert(dims.begin(), int64_t(std::max<int>(8, sc.batch_size)));
      return Tensor::normal(Shape(dims), 0, 1, init);
    };
    check_shards(name, sc);
    stage = make_stage(name, cfg, data, split, init, random_latents);
    stage->model().train();
    optim = std::make_unique<nn::AdamW>(stage->model().named_parameters(),
                                        nn::AdamWOptions(sc.lr).weight_decay(sc.weight_decay));
    params = stage->model().parameters();
  }
  std::string stage_name;
  RunConfig cfg;
  StageConfig sc;
  ReduceOptions reduce;
  Rng init, rng;
  Split split;
  std::unique_ptr<Stage> stage;
  std::unique_ptr<nn::AdamW> optim;
  std::vector<Tensor> params;
  int64_t step = 0;
};

StepRunner::StepRunner(const std::string& stage, const RunConfig& cfg, const std::vector<UdcGrid>& data,
                       const ReduceOptions& reduce)
    : state_(std::make_unique<State>(stage, cfg, data, reduce)) {}
StepRunner::~StepRunner() = default;

float StepRunner::step() {
  LossRow row;
  row.lr = warmup_lr(state_->sc, state_->step);
  optimisation_step(*state_->stage, *state_->optim, state_->params, state_->sc, state_->step, state_->rng, row,
                    state_->reduce);
  ++state_->step;
  return row.loss;
}

int64_t StepRunner::parameter_count() const { return state_->stage->model().parameter_count(); }

int64_t StepRunner::buckets() const { return int64_t(bucket_ranges(state_->params, state_->reduce).size()); }

int64_t StepRunner::reduced_bytes() const {
  return int64_t(sizeof(float)) * reduced_floats(state_->params, int(loss_extra_names(state_->stage_name).size()));
}

}  // namespace genudc
