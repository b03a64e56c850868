// Generation from a trained run folder or a shipped model folder (train/pipeline.h): latent DDPM/DDIM -> VAE decoder -> F (thresholded at 0, inner
// edges only) -> vertex refiner -> V. With model.joint_fv (the ablation) V comes from the decoder's
// last three channels instead and no refiner is used. The diffusion uses its EMA weights.
#pragma once
#include <cstdint>
#include <string>
#include <vector>

#include "train/dataset.h"
#include "train/pipeline.h"
#include "udc/udc_grid.h"

namespace genudc {

struct GenerateOptions {
  std::string dir;       // run folder or model folder
  int n = 8;
  std::string sampler;   // "ddpm" | "ddim"; empty = the config's
  int steps = 0;         // DDIM steps; 0 = the config's
  double eta = -1;       // DDIM noise in [0, 1]; < 0 = the config's
  uint64_t seed = 1;
  int batch = 4;         // samples per network evaluation
  bool progress = true;
  int trajectory_frames = 0;  // > 0: also decode the x0 estimate at this many evenly spaced steps
  // Only batches [first_batch, last_batch) of the ceil(n / batch) (last_batch -1: to the end), so that
  // processes can share the samples (`genudc sample` under MPI): each batch has its own seeded Rng,
  // so a share's shapes are those of the whole run.
  int first_batch = 0, last_batch = -1;
};

// One sample's way from noise to its shape: the decoded x0 estimate at a few timesteps (largest t
// first; the last frame is the sample itself).
struct Trajectory {
  std::vector<int> t;
  std::vector<UdcGrid> frames;
};

// Shapes named "sample_0000", ...; sample i depends on (seed, i) and the batch size. `latents`, when
// given, receives the sampled latents (n, c, r, r, r) in the diffusion's normalised space (rows of batches
// outside [first_batch, last_batch) unspecified).
// `trajectories`, when given and opt.trajectory_frames > 0, receives one Trajectory per sample.
std::vector<UdcGrid> generate(const GenerateOptions& opt, Tensor* latents = nullptr,
                                 std::vector<Trajectory>* trajectories = nullptr);
// The same with an already loaded pipeline (opt.dir unused).
std::vector<UdcGrid> generate(const Pipeline& p, const GenerateOptions& opt, Tensor* latents = nullptr,
                                 std::vector<Trajectory>* trajectories = nullptr);
// F and V of decoded latents: z (N, c, r, r, r) in the VAE's latent space (de-normalised).
std::vector<UdcGrid> decode_latents(const Pipeline& p, const Tensor& z, const std::string& name_prefix, int first_index);

}  // namespace genudc
