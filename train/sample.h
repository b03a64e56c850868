// Generation from a trained run folder: latent DDPM/DDIM -> VAE decoder -> F (thresholded at 0, inner
// edges only) -> vertex refiner -> V. With model.joint_fv (the ablation) V comes from the decoder's
// last three channels instead and no refiner is used. The diffusion uses its EMA weights.
#pragma once
#include <cstdint>
#include <string>
#include <vector>

#include "train/dataset.h"

namespace genudc {

struct GenerateOptions {
  std::string run_dir;
  int n = 8;
  std::string sampler;   // "ddpm" | "ddim"; empty = the config's
  int steps = 0;         // DDIM steps; 0 = the config's
  uint64_t seed = 1;
  int batch = 4;         // samples per network evaluation
  bool progress = true;
};

// Shapes named "sample_0000", ...; sample i depends on (seed, i) and the batch size.
std::vector<GridSample> generate(const GenerateOptions& opt);

// F (3 X^3) from decoder outputs f_hat (3 X^3, values around -1 / +1): 1 where f_hat > 0 on inner
// edges (F[c, i, j, k] with the two other node coordinates >= 1), 0 elsewhere.
std::vector<uint8_t> threshold_faces(const float* f_hat, int X);
// V (3 X^3 in [0, 1]) from refiner outputs in [-1, 1] ((v + 1) / 2, clamped); cubes that carry no
// vertex get 0.5, as the fitter writes them.
std::vector<float> vertices_from_output(const float* v_out, const std::vector<uint8_t>& F, int X);

}  // namespace genudc
