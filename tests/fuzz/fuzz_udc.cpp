// libFuzzer target: the safetensors container and the .udc content checks.
#include <exception>

#include "fuzz_common.h"
#include "udc/udc_file.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  try {
    const genudc::SafeTensors st = genudc::parse_safetensors(std::vector<uint8_t>(data, data + size), "fuzz.udc");
    const genudc::UdcGrid g = genudc::udc_from_safetensors(st);
    if (g.F.size() != g.cells() * 3 || g.V.size() != g.cells() * 3) std::abort();
  } catch (const std::exception&) {
  }
  return 0;
}
