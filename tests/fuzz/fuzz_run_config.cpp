// libFuzzer target: run configs (JSON: nesting, types, ranges, unknown keys, the model preset).
#include <exception>
#include <string>

#include "fuzz_common.h"
#include "train/run_config.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  try {
    const genudc::RunConfig c =
        genudc::run_config_from_json_text(std::string(reinterpret_cast<const char*>(data), size), "fuzz.json");
    // A config that parses must round-trip.
    if (genudc::run_config_to_json_text(genudc::run_config_from_json_text(genudc::run_config_to_json_text(c), "again")) !=
        genudc::run_config_to_json_text(c))
      std::abort();
  } catch (const std::exception&) {
  }
  return 0;
}
