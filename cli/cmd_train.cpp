// `genudc train vae|diffusion|refiner --data DIR --config FILE --out RUN_DIR [--steps N] [--resume]
//  [--json SUMMARY] [--no-overlap] [--bucket-mb MB] [--precision fp32|bf16]`: one training stage (train/trainer.h). Also writes
//  RUN_DIR/split.json (the names of the training and held-out shapes).
#include <cstdio>
#include <filesystem>
#include <memory>
#include <nlohmann/json.hpp>

#include "command.h"
#include "tensor/distributed.h"
#include "tensor/fileio.h"
#include "tensor/json_text.h"
#include "train/trainer.h"

namespace {

struct TrainCliOptions {
  std::string stage, data, config, out, json;
  int64_t steps = -1;
  bool resume = false;
  genudc::ReduceOptions reduce;
  std::optional<genudc::Precision> precision;
};

// RUN_DIR/split.json: the file stems of the training and held-out shapes, so that held-out figures can be
// computed on exactly the shapes the run never saw (docs/results.md).
void write_split(const std::string& run_dir, const genudc::RunConfig& cfg, const std::vector<genudc::UdcGrid>& data) {
  const genudc::Split split = genudc::make_split(int(data.size()), cfg.data.holdout_fraction, cfg.data.seed);
  nlohmann::json j = {{"train", nlohmann::json::array()}, {"holdout", nlohmann::json::array()}};
  for (int i : split.train) j["train"].push_back(data[size_t(i)].name);
  for (int i : split.holdout) j["holdout"].push_back(data[size_t(i)].name);
  genudc::write_file_atomic((std::filesystem::path(run_dir) / "split.json").string(), genudc::json_text(j, 2) + "\n");
}

void run_train(const TrainCliOptions& o) {
  std::string config = o.config;
  const std::string saved = (std::filesystem::path(o.out) / "config.json").string();
  if (config.empty()) {
    if (!std::filesystem::exists(saved))
      throw genudc::dist::AgreedError("--config is required for a new run folder");  // seen by every rank
    config = saved;
  }
  genudc::RunConfig cfg;
  std::vector<genudc::UdcGrid> data;
  genudc::dist::agree([&] {  // a bad file on any rank stops all ranks with one message
    cfg = genudc::load_run_config(config);
    data = genudc::load_udc_folder(o.data);
  });
  genudc::TrainOptions t;
  t.run_dir = o.out;
  t.steps = o.steps;
  t.resume = o.resume;
  t.reduce = o.reduce;
  t.precision = o.precision;
  const genudc::TrainResult r = genudc::train_stage(o.stage, cfg, data, t);
  if (genudc::dist::is_root()) write_split(o.out, cfg, data);
  const int64_t ran = r.steps - r.start_step;
  const float first = r.log.empty() ? 0.0f : r.log.front().loss, last = r.log.empty() ? 0.0f : r.log.back().loss;
  std::printf("%s: steps %lld -> %lld in %.1f s (%.2f steps/s, %s), loss %.5g -> %.5g, %d shapes, checkpoint %s\n",
              o.stage.c_str(), (long long)r.start_step, (long long)r.steps, r.seconds,
              r.seconds > 0 ? double(ran) / r.seconds : 0.0, genudc::precision_name(r.precision), double(first),
              double(last), int(data.size()), r.checkpoint.c_str());
  if (!o.json.empty() && genudc::dist::is_root()) {
    nlohmann::json j = {{"stage", o.stage},        {"start_step", r.start_step},
                        {"steps", r.steps},        {"seconds", r.seconds},
                        {"first_loss", first},     {"last_loss", last},
                        {"shapes", data.size()},   {"checkpoint", r.checkpoint},
                        {"precision", genudc::precision_name(r.precision)},
                        {"loss_csv", genudc::loss_csv_path(o.out, o.stage)}};
    genudc::write_file_atomic(o.json, genudc::json_text(j, 2) + "\n");
  }
}

genudc::CommandRegistrar reg("train", "Train one stage: the VAE, the latent diffusion or the vertex refiner",
                             [](CLI::App& cmd) {
                               auto o = std::make_shared<TrainCliOptions>();
                               cmd.add_option("stage", o->stage, "vae | diffusion | refiner")
                                   ->required()
                                   ->check(CLI::IsMember({"vae", "diffusion", "refiner"}));
                               cmd.add_option("--data", o->data, "Folder of .udc files (genudc fit)")->required();
                               cmd.add_option("--config", o->config, "Run config (configs/*.json); default: RUN_DIR/config.json");
                               cmd.add_option("--out", o->out, "Run folder (checkpoints, loss logs)")->required();
                               cmd.add_option("--steps", o->steps, "Total steps of the stage (default: the config's)")
                                   ->check(CLI::PositiveNumber);
                               cmd.add_flag("--resume", o->resume, "Continue from RUN_DIR/<stage>.ckpt");
                               cmd.add_option("--json", o->json, "Write a JSON summary of the run here");
                               genudc::add_threads_option(cmd);
                               genudc::add_reduce_options(cmd, o->reduce);
                               genudc::add_precision_option(cmd, o->precision, "the config's train.STAGE.precision, fp32");
                               cmd.callback([o] { run_train(*o); });
                             });

}  // namespace

void genudc::add_reduce_options(CLI::App& cmd, ReduceOptions& r) {
  cmd.add_flag("!--no-overlap", r.overlap,
               "With shards > 1: sum the gradients in one piece after the backward pass, not in buckets during it");
  cmd.add_option("--bucket-mb", r.bucket_mb, "With shards > 1: MiB of gradient per bucket summed during the backward pass")
      ->capture_default_str()
      ->check(CLI::PositiveNumber);
}
