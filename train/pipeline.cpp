#include "pipeline.h"

#include <filesystem>

#include "nn/checkpoint.h"
#include "tensor/fileio.h"
#include "tensor/rng.h"

namespace genudc {

namespace fs = std::filesystem;

namespace {

std::string weights_path(const std::string& dir, const std::string& stage, bool model_folder) {
  return (fs::path(dir) / (stage + (model_folder ? ".safetensors" : ".ckpt"))).string();
}

// Loads `stage` into `model`; the diffusion of a run folder brings its EMA, swapped into the model.
nn::Metadata load_stage(const Pipeline& p, const std::string& stage, nn::Module& model) {
  const std::string path = weights_path(p.dir, stage, p.model_folder);
  if (!fs::exists(path)) throw FileError(path, p.model_folder ? "missing from the model folder" : "missing: train this stage first");
  nn::LoadOptions lo;
  lo.expected_config = nn::model_config_to_string(p.cfg.model);
  std::unique_ptr<nn::Ema> ema;
  if (stage == "diffusion" && !p.model_folder) {
    ema = std::make_unique<nn::Ema>(model, p.cfg.ddpm.ema_decay);
    lo.ema = ema.get();
  }
  nn::Metadata m = nn::load_checkpoint(path, model, lo);
  if (m.count("stage") && m.at("stage") != stage) throw FileError(path, "is a " + m.at("stage") + " checkpoint, not " + stage);
  if (ema) ema->swap(model);  // the EMA weights are the ones to sample with
  model.eval();
  return m;
}

}  // namespace

Pipeline load_pipeline(const std::string& dir, bool need_diffusion) {
  Pipeline p;
  p.dir = dir;
  const std::string config = (fs::path(dir) / "config.json").string();
  if (!fs::exists(config)) throw FileError(config, "missing: not a run or model folder");
  p.cfg = load_run_config(config);
  p.model_folder = fs::exists(weights_path(dir, "vae", true));
  Rng init(0);
  p.vae = std::make_unique<nn::Vae>(p.cfg.model, init);
  load_stage(p, "vae", *p.vae);
  const std::string dpath = weights_path(dir, "diffusion", p.model_folder);
  if (need_diffusion || fs::exists(dpath)) {
    p.eps_net = nn::make_diffusion_unet(p.cfg.model, init);
    const nn::Metadata m = load_stage(p, "diffusion", *p.eps_net);
    if (!m.count("latent_stats")) throw FileError(dpath, "no latent statistics");
    try {
      p.stats = LatentStats::from_string(m.at("latent_stats"));
    } catch (const std::invalid_argument& e) {
      throw FileError(dpath, e.what());
    }
  }
  if (!p.cfg.model.joint_fv) {
    p.refiner = nn::make_refiner(p.cfg.model, init);
    load_stage(p, "refiner", *p.refiner);
  }
  return p;
}

void export_pipeline(const std::string& run_dir, const std::string& out_dir) {
  const Pipeline p = load_pipeline(run_dir);
  if (p.model_folder) throw FileError(run_dir, "is already a model folder");
  fs::create_directories(out_dir);
  auto save = [&](const std::string& stage, const nn::Module& model, nn::Metadata extra) {
    const std::string from = weights_path(run_dir, stage, false);
    const nn::Metadata src = nn::read_checkpoint_metadata(from);
    extra["config"] = nn::model_config_to_string(p.cfg.model);
    extra["stage"] = stage;
    extra["step"] = std::to_string(nn::metadata_int(src, "step", from));
    extra["last_loss"] = src.count("last_loss") ? src.at("last_loss") : "";
    extra["weights"] = stage == "diffusion" ? "ema" : "final";
    nn::save_checkpoint(weights_path(out_dir, stage, true), model, extra);
  };
  save("vae", *p.vae, {});
  save("diffusion", *p.eps_net, {{"latent_stats", p.stats.to_string()}});
  if (p.refiner) save("refiner", *p.refiner, {});
  write_file_atomic((fs::path(out_dir) / "config.json").string(), run_config_to_json_text(p.cfg));
}

}  // namespace genudc
