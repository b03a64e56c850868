// libFuzzer target: point clouds (.npy when the input starts with the npy magic, else .xyz), then the
// metrics' entry on what loaded: every coordinate finite and within kMaxPointCoordinate.
#include <cstring>
#include <exception>

#include "eval/pointcloud.h"
#include "fuzz_common.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const bool npy = size >= 6 && std::memcmp(data, "\x93NUMPY", 6) == 0;
  const std::string path = genudc_fuzz::write_input(data, size, npy ? ".npy" : ".xyz");
  genudc::PointCloud pc;
  try {
    pc = genudc::read_point_cloud(path);
  } catch (const std::exception&) {
    return 0;
  }
  genudc::check_cloud(pc, "fuzz");  // throws (a finding) if the loader let a bad value through
  genudc::normalize_cloud(pc, genudc::Normalization::paper, false);
  genudc::check_cloud(pc, "fuzz normalised");
  return 0;
}
