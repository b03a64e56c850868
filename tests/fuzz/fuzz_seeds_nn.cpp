// Writes the seed corpora of fuzz_checkpoint (save_checkpoint: a full training checkpoint with model,
// AdamW state, EMA, config, step and rng, and a weights-only one) and fuzz_run_config
// (run_config_to_json_text of the defaults, and a small hand-written config).
// Usage: fuzz_seeds_nn OUT_DIR  -> OUT_DIR/checkpoint/*.ckpt, OUT_DIR/run_config/*.json
#include <filesystem>

#include "fuzz_model.h"
#include "nn/checkpoint.h"
#include "nn/config.h"
#include "tensor/fileio.h"
#include "tensor/rng.h"
#include "train/run_config.h"

using namespace genudc;

int main(int argc, char** argv) {
  if (argc != 2) return 2;
  const std::filesystem::path out = std::filesystem::path(argv[1]) / "checkpoint";
  const std::filesystem::path cfg = std::filesystem::path(argv[1]) / "run_config";
  std::filesystem::create_directories(out);
  std::filesystem::create_directories(cfg);
  auto put = [&](const char*, const char* name, const std::string& text) { write_file_atomic((cfg / name).string(), text); };
  Rng rng(7);
  genudc_fuzz::TinyModel model(rng);
  nn::AdamW optim(model.named_parameters(), nn::AdamWOptions());
  nn::Ema ema(model, 0.9f);
  const nn::Metadata meta{{"config", nn::model_config_to_string(nn::ModelConfig())}, {"step", "3"},
                          {"rng", nn::rng_state_to_string(rng)}};
  nn::save_checkpoint((out / "full.ckpt").string(), model, meta, &optim, &ema);
  nn::save_checkpoint((out / "model_only.ckpt").string(), model, {{"step", "1"}});
  put("run_config", "default.json", run_config_to_json_text(RunConfig()));
  put("run_config", "small.json",
      R"({"name": "t", "model": {"resolution": 16}, "train": {"vae": {"steps": 2, "batch_size": 1}},)"
      R"( "data": {"augment": "mirror"}, "sample": {"steps": 5}})");

  return 0;
}
