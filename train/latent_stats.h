// Per-channel statistics of the diffusion's cached latents and the normalisation it trains in
// (ddpm.latent_norm), kept in the diffusion checkpoint's "latent_stats" metadata.
//   minmax  z_norm = 2 (z - min) / (max - min) - 1: the cache spans [-1, 1] exactly;
//   std     z_norm = (z - mean) / std: unit variance per channel, as latent diffusion scales its
//           latents; `bound` = the largest |z_norm| of the cache, the sampler's x0 clip.
// With minmax the cache's spread can be far below the noise's (one outlier stretches the range), so
// that the diffusion sees almost only noise; `genudc diagnose` shows the spread.
#pragma once
#include <string>
#include <vector>

#include "tensor/tensor.h"

namespace genudc {

struct LatentStats {
  std::string mode = "minmax";  // "minmax" | "std"
  std::vector<float> min, max;  // minmax: one per latent channel
  std::vector<float> mean, std; // std: one per latent channel
  float bound = 1.0f;           // |z_norm| <= bound over the cache
  void normalize(Tensor& z) const;    // in place, z (N, c, ...)
  void denormalize(Tensor& z) const;  // in place
  // minmax: "min0,min1,...;max0,max1,..."; std: "std;mean0,...;std0,...;bound"; round-trip floats.
  std::string to_string() const;
  static LatentStats from_string(const std::string& s);  // throws std::invalid_argument
  // Over all items and voxels of each channel.
  static LatentStats of(const Tensor& z, const std::string& mode = "minmax");
};

}  // namespace genudc
