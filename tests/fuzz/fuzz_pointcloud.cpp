// libFuzzer target: point clouds (.npy when the input starts with the npy magic, else .xyz), parsed in
// memory by parse_point_cloud (what read_point_cloud runs on the file's bytes), then the metrics'
// entry on what loaded: every coordinate finite and within kMaxPointCoordinate.
#include <cstring>
#include <exception>

#include "eval/pointcloud.h"
#include "fuzz_common.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const bool npy = size >= 6 && std::memcmp(data, "\x93NUMPY", 6) == 0;
  genudc::PointCloud pc;
  try {
    pc = genudc::parse_point_cloud(std::vector<uint8_t>(data, data + size), npy, npy ? "fuzz.npy" : "fuzz.xyz");
  } catch (const std::exception&) {
    return 0;
  }
  genudc::check_cloud(pc, "fuzz");  // throws (a finding) if the loader let a bad value through
  genudc::normalize_cloud(pc, genudc::Normalization::paper, false);
  genudc::check_cloud(pc, "fuzz normalised");
  return 0;
}
