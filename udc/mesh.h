// A triangle mesh as genudc passes it around: double-precision positions (exact tie rules in fitting
// need them) and 0-based triangle indices. Reading/writing files: udc/mesh_io.h.
#pragma once
#include <array>
#include <cstdint>
#include <string>
#include <vector>

namespace genudc {

using Vec3d = std::array<double, 3>;
using Tri = std::array<int32_t, 3>;

struct TriMesh {
  std::vector<Vec3d> vertices;
  std::vector<Tri> faces;
  std::string source;  // file it came from, for messages
};

}  // namespace genudc
