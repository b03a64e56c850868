// libFuzzer target: the mesh parser of one format (GENUDC_FUZZ_FORMAT: "obj", "off", "ply", "stl").
#include <exception>

#include "fuzz_common.h"
#include "udc/mesh_io.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  try {
    const genudc::TriMesh m = genudc::parse_mesh(std::vector<uint8_t>(data, data + size), GENUDC_FUZZ_FORMAT, "fuzz");
    genudc::validate_mesh(m);  // what the parser returns must be a valid mesh
  } catch (const std::exception&) {
  }
  return 0;
}
