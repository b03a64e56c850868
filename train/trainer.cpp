#include "train/trainer.h"

#include <chrono>
#include <cmath>
#include <filesystem>
#include <memory>
#include <stdexcept>

#include "nn/checkpoint.h"
#include "tensor/distributed.h"
#include "tensor/fileio.h"
#include "tensor/progress.h"
#include "train/latent_cache.h"
#include "train/loss_plot.h"
#include "train/stage.h"

namespace genudc {

namespace fs = std::filesystem;

namespace {

// Checks RUN_DIR/<stage>.ckpt against opt.resume and, resuming, loads the weights, the AdamW state,
// the EMA, the Rng and the loss log from it (res.start_step, res.log).
void resume(const TrainOptions& opt, const std::string& stage, const RunConfig& cfg, Stage& learner, nn::AdamW& optim,
            Rng& rng, TrainResult& res) {
  if (fs::exists(res.checkpoint) && !opt.resume)
    throw FileError(res.checkpoint, "exists; pass --resume to continue it or use a new --out folder");
  if (!opt.resume) return;
  if (!fs::exists(res.checkpoint)) throw FileError(res.checkpoint, "no checkpoint to resume from");
  nn::LoadOptions lo;
  lo.optimizer = &optim;
  lo.ema = learner.ema();
  lo.expected_config = nn::model_config_to_string(cfg.model);
  const nn::Metadata m = nn::load_checkpoint(res.checkpoint, learner.model(), lo);
  if (m.count("stage") == 0 || m.at("stage") != stage) throw FileError(res.checkpoint, "is not a " + stage + " checkpoint");
  learner.check_meta(m, res.checkpoint);
  res.start_step = nn::metadata_int(m, "step", res.checkpoint);
  try {
    nn::rng_state_from_string(nn::metadata_entry(m, "rng", res.checkpoint), rng);
  } catch (const std::invalid_argument& e) {
    throw FileError(res.checkpoint, std::string("metadata 'rng': ") + e.what());
  }
  res.log = parse_loss_log_csv(nn::metadata_entry(m, "loss_log", res.checkpoint), res.checkpoint);
  if (int64_t(res.log.size()) != res.start_step) throw FileError(res.checkpoint, "loss log does not match the step");
  if (res.start_step > res.steps)
    throw FileError(res.checkpoint, "is at step " + std::to_string(res.start_step) + ", beyond " +
                                        (opt.steps > 0 ? "--steps " : "the config's steps ") + std::to_string(res.steps) +
                                        ": give at least " + std::to_string(res.start_step) + " steps to resume it");
}

}  // namespace

TrainResult train_stage(const std::string& stage, const RunConfig& cfg, const std::vector<UdcGrid>& data,
                        const TrainOptions& opt) {
  const StageConfig& sc = cfg.stage(stage);
  dist::agree([&] {
    check_shards(stage, sc);
    if (stage == "refiner" && cfg.model.joint_fv)
      throw std::invalid_argument("the joint_fv ablation has no refiner (V comes from the VAE decoder)");
    if (data.empty()) throw std::invalid_argument("no training data");
    if (data.front().X != cfg.model.resolution)
      throw std::invalid_argument("data resolution " + std::to_string(data.front().X) +
                                  " but the config's model.resolution is " + std::to_string(cfg.model.resolution));
    if (dist::is_root()) check_run_dir(cfg, opt.run_dir);
  });
  const auto t0 = std::chrono::steady_clock::now();
  const PrecisionScope precision(opt.precision.value_or(sc.precision));  // for this stage only
  const Split split = make_split(int(data.size()), cfg.data.holdout_fraction, cfg.data.seed);
  Rng init(sc.seed);
  std::unique_ptr<Stage> learner =
      make_stage(stage, cfg, data, split, init, [&] { return cached_latents(cfg, data, split, opt.run_dir, opt.progress); });
  nn::Module& model = learner->model();
  model.train();
  nn::AdamW optim(model.named_parameters(), nn::AdamWOptions(sc.lr).weight_decay(sc.weight_decay));
  Rng rng(loop_rng_seed(sc));

  TrainResult res;
  res.stage = stage;
  res.precision = compute_precision();
  res.checkpoint = checkpoint_path(opt.run_dir, stage);
  res.steps = opt.steps > 0 ? opt.steps : sc.steps;
  dist::agree([&] { resume(opt, stage, cfg, *learner, optim, rng, res); });
  const std::vector<Tensor> params = model.parameters();
  auto save = [&](int64_t step) {  // rank 0 alone writes
    if (!dist::is_root()) return;
    nn::Metadata m = learner->meta();
    m["config"] = nn::model_config_to_string(cfg.model);
    m["run_config"] = run_config_to_json_text(cfg);
    m["stage"] = stage;
    m["step"] = std::to_string(step);
    m["rng"] = nn::rng_state_to_string(rng);
    m["loss_log"] = loss_log_csv(stage, res.log);
    m["last_loss"] = res.log.empty() ? "" : round_trip(res.log.back().loss);
    m["precision"] = precision_name(res.precision);  // of the steps since the last start (docs/training.md)
    nn::save_checkpoint(res.checkpoint, model, m, &optim, learner->ema());
    write_file_atomic(loss_csv_path(opt.run_dir, stage), loss_log_csv(stage, res.log));
  };

  Progress bar("train " + stage, std::max<int64_t>(0, res.steps - res.start_step), opt.progress);
  for (int64_t step = res.start_step; step < res.steps; ++step) {
    LossRow row;
    row.step = step + 1;
    row.lr = warmup_lr(sc, step);
    optimisation_step(*learner, optim, params, sc, step, rng, row, opt.reduce);
    if (!std::isfinite(row.loss))
      throw dist::AgreedError(stage + ": the loss is not finite at step " + std::to_string(step + 1) +
                               " (lower the lr in the config?)");
    res.log.push_back(row);
    bar.tick();
    bar.set_status("loss " + round_trip(row.loss));
    if ((step + 1) % sc.checkpoint_every == 0 || step + 1 == res.steps) save(step + 1);
  }
  bar.finish();
  if (dist::is_root()) {
    if (res.start_step >= res.steps && !res.log.empty())
      write_file_atomic(loss_csv_path(opt.run_dir, stage), loss_log_csv(stage, res.log));
    std::vector<float> losses;
    for (const LossRow& r : res.log) losses.push_back(r.loss);
    write_loss_plot(loss_plot_path(opt.run_dir, stage), losses, stage_loss_labels(stage));
  }
  res.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return res;
}

}  // namespace genudc
