// libFuzzer target: checkpoint loading (container, metadata, tensors, optimiser and EMA state, the
// config check) into a tiny model, plus the metadata readers the trainer and sampler use.
#include <exception>

#include "fuzz_common.h"
#include "fuzz_model.h"
#include "nn/checkpoint.h"
#include "nn/config.h"
#include "tensor/rng.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace genudc;
  static Rng rng(1);
  static genudc_fuzz::TinyModel model(rng);
  static nn::AdamW optim(model.named_parameters(), nn::AdamWOptions());
  static nn::Ema ema(model, 0.9f);
  const std::string path = genudc_fuzz::write_input(data, size, ".ckpt");
  try {
    const nn::Metadata m = nn::read_checkpoint_metadata(path);
    (void)nn::metadata_int(m, "step", path);
    Rng r(2);
    nn::rng_state_from_string(nn::metadata_entry(m, "rng", path), r);
  } catch (const std::exception&) {
  }
  for (int variant = 0; variant < 2; ++variant) {
    try {
      nn::LoadOptions opt;
      if (variant == 1) {
        opt.optimizer = &optim;
        opt.ema = &ema;
        opt.expected_config = nn::model_config_to_string(nn::ModelConfig());
      }
      nn::load_checkpoint(path, model, opt);
    } catch (const std::exception&) {
    }
  }
  return 0;
}
