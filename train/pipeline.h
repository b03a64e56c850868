// The trained networks of a generation pipeline, loaded from a run folder or a shipped model folder,
// and the export from the first to the second.
//
//   run folder   (genudc train --out):  config.json, vae.ckpt, diffusion.ckpt, refiner.ckpt — training
//                checkpoints with AdamW state; the diffusion's EMA weights are swapped in on load.
//   model folder (genudc export, models/): config.json, vae.safetensors, diffusion.safetensors,
//                refiner.safetensors — weights only (the diffusion's are its EMA), each with the model
//                config, the stage, its step and (diffusion) the latent statistics in the metadata,
//                plus MODEL_CARD.md. About a quarter of a run folder's size.
// A joint_fv (ablation) pipeline has no refiner.
#pragma once
#include <memory>
#include <string>

#include "nn/unet.h"
#include "nn/vae.h"
#include "train/run_config.h"
#include "train/latent_stats.h"

namespace genudc {

struct Pipeline {
  RunConfig cfg;
  std::unique_ptr<nn::Vae> vae;
  std::unique_ptr<nn::UNet3d> eps_net;  // null when loaded without the diffusion
  std::unique_ptr<nn::UNet3d> refiner;  // null for joint_fv
  LatentStats stats;                    // of the diffusion's latents
  std::string dir;
  bool model_folder = false;
};

// Loads every stage of `dir` (either layout) in eval mode; with need_diffusion = false the diffusion
// stage may be missing (diagnosing the VAE and refiner before it is trained). Throws FileError naming
// the file for a missing or invalid one.
Pipeline load_pipeline(const std::string& dir, bool need_diffusion = true);

// Writes the model folder `out_dir` from the run folder `run_dir` (all stages, weights only).
void export_pipeline(const std::string& run_dir, const std::string& out_dir);

}  // namespace genudc
