// The files of a run folder (RUN_DIR): config.json, <stage>.ckpt, <stage>_loss.csv, <stage>_loss.png
// and latents.safetensors (the diffusion stage's cache of VAE latents).
#pragma once
#include <string>

#include "train/run_config.h"

namespace genudc {

std::string checkpoint_path(const std::string& run_dir, const std::string& stage);
std::string loss_csv_path(const std::string& run_dir, const std::string& stage);
std::string loss_plot_path(const std::string& run_dir, const std::string& stage);
std::string latent_cache_path(const std::string& run_dir);

// Creates RUN_DIR and writes RUN_DIR/config.json on first use; throws FileError when the folder was
// made with a different config (compared as parsed, so keys added later with defaults still match).
void check_run_dir(const RunConfig& cfg, const std::string& run_dir);

}  // namespace genudc
