// Helpers shared by the tests/test_train_*.cpp files.
#pragma once
#include "train/run_config.h"

namespace train_test {

// A run config with models smaller than tiny-16, so that training tests run in seconds on the
// reference kernels: X = 8, latent 2 x 2^3, widths 4-8. Stage settings stay the defaults.
inline genudc::RunConfig tiny_model_config() {
  genudc::RunConfig c;
  c.name = "test";
  c.model = genudc::nn::model_preset("tiny-16");
  c.model.resolution = 8;
  c.model.vae.latent_channels = 2;
  c.model.vae.base_channels = 4;
  c.model.vae.max_groups = 2;
  c.model.diffusion.base_channels = 8;
  c.model.diffusion.attention_resolutions = {1};
  c.model.diffusion.max_groups = 2;
  c.model.refiner.base_channels = 4;
  c.model.refiner.max_groups = 2;
  return c;
}

}  // namespace train_test
