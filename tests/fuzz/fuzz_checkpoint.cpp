// libFuzzer target: checkpoint loading (container, metadata, tensors, optimiser and EMA state, the
// config check) into a tiny model, plus the metadata readers the trainer and sampler use. The input is
// parsed once (parse_safetensors, what load_safetensors runs on the file's bytes) and that container
// goes through every reader: the path versions of load_checkpoint / read_checkpoint_metadata are these
// same functions after the file read, so parsing the bytes three times would test nothing more.
#include <exception>

#include "fuzz_common.h"
#include "fuzz_model.h"
#include "nn/checkpoint.h"
#include "nn/config.h"
#include "tensor/rng.h"
#include "tensor/safetensors.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace genudc;
  static Rng rng(1);
  static genudc_fuzz::TinyModel model(rng);
  static nn::AdamW optim(model.named_parameters(), nn::AdamWOptions());
  static nn::Ema ema(model, 0.9f);
  static const std::string expected_config = nn::model_config_to_string(nn::ModelConfig());
  SafeTensors st;
  try {
    st = parse_safetensors(std::vector<uint8_t>(data, data + size), "fuzz.ckpt");
  } catch (const std::exception&) {
    return 0;
  }
  try {
    const nn::Metadata m = nn::checkpoint_metadata(st);
    (void)nn::metadata_int(m, "step", st.source);
    Rng r(2);
    nn::rng_state_from_string(nn::metadata_entry(m, "rng", st.source), r);
  } catch (const std::exception&) {
  }
  for (int variant = 0; variant < 2; ++variant) {
    try {
      nn::LoadOptions opt;
      if (variant == 1) {
        opt.optimizer = &optim;
        opt.ema = &ema;
        opt.expected_config = expected_config;
      }
      nn::load_checkpoint(st, model, opt);
    } catch (const std::exception&) {
    }
  }
  return 0;
}
