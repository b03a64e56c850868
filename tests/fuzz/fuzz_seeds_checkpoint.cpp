// Writes the seed corpus of fuzz_checkpoint with save_checkpoint: a full training checkpoint (model,
// AdamW state, EMA, config, step, rng) and a weights-only one.
// Usage: fuzz_seeds_checkpoint OUT_DIR  -> OUT_DIR/checkpoint/*.ckpt
#include <filesystem>

#include "nn/checkpoint.h"
#include "nn/config.h"
#include "nn/layers.h"
#include "tensor/rng.h"

using namespace genudc;

int main(int argc, char** argv) {
  if (argc != 2) return 2;
  const std::filesystem::path out = std::filesystem::path(argv[1]) / "checkpoint";
  std::filesystem::create_directories(out);
  Rng rng(7);
  nn::Linear model(nn::LinearOptions(3, 2), rng);
  nn::AdamW optim(model.named_parameters(), nn::AdamWOptions());
  nn::Ema ema(model, 0.9f);
  const nn::Metadata meta{{"config", nn::model_config_to_string(nn::ModelConfig())}, {"step", "3"},
                          {"rng", nn::rng_state_to_string(rng)}};
  nn::save_checkpoint((out / "full.ckpt").string(), model, meta, &optim, &ema);
  nn::save_checkpoint((out / "model_only.ckpt").string(), model, {{"step", "1"}});

  return 0;
}
