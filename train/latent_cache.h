// The diffusion stage's training data: the VAE input of every training item (and of its symmetric
// copies, ddpm.latent_copies) encoded to the latent mean mu by the run's trained VAE, no
// reparameterisation. Cached in RUN_DIR/latents.safetensors with the VAE checkpoint's step and last
// loss and the item list in its metadata; a cache that does not match them is re-encoded.
#pragma once
#include <string>
#include <vector>

#include "tensor/tensor.h"
#include "train/dataset.h"
#include "train/run_config.h"

namespace genudc {

// (M, c, r, r, r): M = the training items times their copies. FileError when RUN_DIR/vae.ckpt is
// missing or a cache file is bad. Under MPI (tensor/distributed.h) a collective: rank 0 encodes or
// reads the cache and writes it, every rank gets the latents.
Tensor cached_latents(const RunConfig& cfg, const std::vector<UdcGrid>& data, const Split& split,
                      const std::string& run_dir, bool show_progress);

}  // namespace genudc
