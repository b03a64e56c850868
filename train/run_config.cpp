#include "run_config.h"

#include <nlohmann/json.hpp>
#include <stdexcept>

#include "tensor/fileio.h"
#include "tensor/json_reader.h"
#include "tensor/json_text.h"

namespace genudc {

using json = nlohmann::json;

namespace {

constexpr int64_t kMaxSteps = 1000000000;
constexpr int kMaxBatchSize = 4096;

void require(bool ok, const std::string& where, const std::string& problem) {
  if (!ok) StrictJsonReader::fail(where, problem);
}

void read_stage(const json& j, const std::string& where, StageConfig& s) {
  StrictJsonReader r(j, where);
  r.read("steps", s.steps);
  r.read("batch_size", s.batch_size);
  r.read("lr", s.lr);
  r.read("warmup_steps", s.warmup_steps);
  r.read("weight_decay", s.weight_decay);
  r.read("grad_clip", s.grad_clip);
  r.read("checkpoint_every", s.checkpoint_every);
  r.read("seed", s.seed);
  r.read("shards", s.shards);
  std::string precision = precision_name(s.precision);
  r.read("precision", precision);
  r.finish();
  try {
    s.precision = parse_precision(precision);
  } catch (const std::invalid_argument& e) {
    StrictJsonReader::fail(where + ".precision", e.what());
  }
  // Upper bounds too: a hostile config must fail here, not allocate a batch of 2^31 grids later.
  require(s.steps >= 1 && s.steps <= kMaxSteps, where + ".steps", "must be in [1, 1e9]");
  require(s.batch_size >= 1 && s.batch_size <= kMaxBatchSize, where + ".batch_size", "must be in [1, 4096]");
  require(s.lr > 0 && s.lr < 1, where + ".lr", "must be in (0, 1)");
  require(s.warmup_steps >= 0 && s.warmup_steps <= kMaxSteps, where + ".warmup_steps", "must be in [0, 1e9]");
  require(s.weight_decay >= 0 && s.weight_decay <= 1e3, where + ".weight_decay", "must be in [0, 1000]");
  require(s.grad_clip >= 0 && s.grad_clip <= 1e30, where + ".grad_clip", "must be in [0, 1e30] (0 = off)");
  require(s.checkpoint_every >= 1 && s.checkpoint_every <= kMaxSteps, where + ".checkpoint_every", "must be in [1, 1e9]");
  require(s.shards >= 1 && s.shards <= s.batch_size, where + ".shards", "must be in [1, batch_size]");
}

json stage_json(const StageConfig& s) {
  json j = {{"steps", s.steps},         {"batch_size", s.batch_size},
            {"lr", s.lr},               {"warmup_steps", s.warmup_steps},
            {"weight_decay", s.weight_decay}, {"grad_clip", s.grad_clip},
            {"checkpoint_every", s.checkpoint_every}, {"seed", s.seed}};
  if (s.shards != 1) j["shards"] = s.shards;  // written only when set: older run folders keep their text
  if (s.precision != Precision::fp32) j["precision"] = precision_name(s.precision);
  return j;
}

RunConfig parse(const json& j, const std::string& src) {
  RunConfig c;
  StrictJsonReader r(j, "");
  r.read("name", c.name);
  if (const json* m = r.child("model")) c.model = nn::model_config_from_json(*m, "model");
  if (const json* d = r.child("data")) {
    StrictJsonReader rd(*d, "data");
    if (const json* a = rd.child("augment")) {  // a mode name; true / false as in older configs (all / none)
      if (a->is_boolean()) c.data.augment = a->get<bool>() ? AugmentMode::all : AugmentMode::none;
      else if (a->is_string()) {
        try {
          c.data.augment = parse_augment_mode(a->get<std::string>());
        } catch (const std::invalid_argument& e) {
          StrictJsonReader::fail("data.augment", e.what());
        }
      } else StrictJsonReader::fail("data.augment", "expected \"none\", \"mirror\", \"up-rotations\" or \"all\", got " + a->dump());
    }
    rd.read("up_axis", c.data.up_axis);
    rd.read("mirror_axis", c.data.mirror_axis);
    rd.read("holdout_fraction", c.data.holdout_fraction);
    rd.read("seed", c.data.seed);
    rd.finish();
    require(c.data.up_axis >= 0 && c.data.up_axis <= 2, "data.up_axis", "must be 0, 1 or 2");
    require(c.data.mirror_axis >= 0 && c.data.mirror_axis <= 2 && c.data.mirror_axis != c.data.up_axis,
            "data.mirror_axis", "must be 0, 1 or 2 and differ from data.up_axis");
    require(c.data.holdout_fraction >= 0 && c.data.holdout_fraction < 1, "data.holdout_fraction", "must be in [0, 1)");
  }
  if (const json* d = r.child("ddpm")) {
    StrictJsonReader rd(*d, "ddpm");
    rd.read("timesteps", c.ddpm.timesteps);
    rd.read("beta_start", c.ddpm.beta_start);
    rd.read("beta_end", c.ddpm.beta_end);
    rd.read("ema_decay", c.ddpm.ema_decay);
    rd.read("latent_copies", c.ddpm.latent_copies);
    rd.read("latent_norm", c.ddpm.latent_norm);
    rd.finish();
    require(c.ddpm.timesteps >= 2 && c.ddpm.timesteps <= 100000, "ddpm.timesteps", "must be in [2, 100000]");
    require(c.ddpm.beta_start > 0 && c.ddpm.beta_start <= c.ddpm.beta_end && c.ddpm.beta_end < 1, "ddpm.beta_start",
            "need 0 < beta_start <= beta_end < 1");
    require(c.ddpm.ema_decay >= 0 && c.ddpm.ema_decay < 1, "ddpm.ema_decay", "must be in [0, 1)");
    require(c.ddpm.latent_norm == "minmax" || c.ddpm.latent_norm == "std", "ddpm.latent_norm", "must be \"minmax\" or \"std\"");
    require(c.ddpm.latent_copies >= 1 && c.ddpm.latent_copies <= 48, "ddpm.latent_copies", "must be in [1, 48]");
  }
  if (const json* t = r.child("train")) {
    StrictJsonReader rt(*t, "train");
    if (const json* s = rt.child("vae")) read_stage(*s, "train.vae", c.vae);
    if (const json* s = rt.child("diffusion")) read_stage(*s, "train.diffusion", c.diffusion);
    if (const json* s = rt.child("refiner")) read_stage(*s, "train.refiner", c.refiner);
    rt.finish();
  }
  if (const json* s = r.child("sample")) {
    StrictJsonReader rs(*s, "sample");
    rs.read("sampler", c.sample.sampler);
    rs.read("steps", c.sample.steps);
    rs.read("clip_x0", c.sample.clip_x0);
    rs.read("f_threshold", c.sample.f_threshold);
    rs.read("eta", c.sample.eta);
    rs.finish();
    require(c.sample.sampler == "ddpm" || c.sample.sampler == "ddim", "sample.sampler", "must be \"ddpm\" or \"ddim\"");
    require(c.sample.steps >= 1 && c.sample.steps <= c.ddpm.timesteps, "sample.steps", "must be in [1, timesteps]");
    require(c.sample.f_threshold > -1 && c.sample.f_threshold < 1, "sample.f_threshold", "must be in (-1, 1)");
    require(c.sample.eta >= 0 && c.sample.eta <= 1, "sample.eta", "must be in [0, 1]");
  }
  r.finish();
  return c;
}

}  // namespace

std::vector<int> augment_symmetries(const DataConfig& d) { return allowed_symmetries(d.augment, d.up_axis, d.mirror_axis); }

const StageConfig& RunConfig::stage(const std::string& n) const {
  if (n == "vae") return vae;
  if (n == "diffusion") return diffusion;
  if (n == "refiner") return refiner;
  throw std::invalid_argument("unknown stage '" + n + "' (known: vae, diffusion, refiner)");
}
StageConfig& RunConfig::stage(const std::string& n) { return const_cast<StageConfig&>(std::as_const(*this).stage(n)); }

RunConfig run_config_from_json_text(const std::string& text, const std::string& source) {
  json j;
  try {
    j = parse_json_bounded(text);
  } catch (const std::invalid_argument& e) {
    throw std::invalid_argument(source + ": invalid JSON: " + e.what());
  }
  try {
    return parse(j, source);
  } catch (const std::invalid_argument& e) {
    throw std::invalid_argument(source + ": " + e.what());
  } catch (const json::exception& e) {
    throw std::invalid_argument(source + ": " + e.what());
  }
}

RunConfig load_run_config(const std::string& path) { return run_config_from_json_text(read_file_text(path), path); }

std::string run_config_to_json_text(const RunConfig& c) {
  json j = {{"name", c.name},
            {"model", json(c.model)},
            {"data",
             {{"augment", augment_mode_name(c.data.augment)},
              {"up_axis", c.data.up_axis},
              {"mirror_axis", c.data.mirror_axis},
              {"holdout_fraction", c.data.holdout_fraction}, {"seed", c.data.seed}}},
            {"ddpm",
             {{"timesteps", c.ddpm.timesteps},
              {"beta_start", c.ddpm.beta_start},
              {"beta_end", c.ddpm.beta_end},
              {"ema_decay", c.ddpm.ema_decay},
              {"latent_copies", c.ddpm.latent_copies},
              {"latent_norm", c.ddpm.latent_norm}}},
            {"train", {{"vae", stage_json(c.vae)}, {"diffusion", stage_json(c.diffusion)}, {"refiner", stage_json(c.refiner)}}},
            {"sample",
             {{"sampler", c.sample.sampler},
              {"steps", c.sample.steps},
              {"clip_x0", c.sample.clip_x0},
              {"f_threshold", c.sample.f_threshold}}}};
  // Written only when set, so that the configs (and checkpoint metadata) of runs made before
  // sample.eta existed stay byte for byte what they were.
  if (c.sample.eta != 0) j["sample"]["eta"] = c.sample.eta;
  return json_text(j, 2) + "\n";
}

}  // namespace genudc
