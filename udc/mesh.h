// A triangle mesh as genudc passes it around: double-precision positions (exact tie rules in fitting
// need them) and 0-based triangle indices. Reading/writing files: udc/mesh_io.h.
#pragma once
#include <algorithm>
#include <array>
#include <cmath>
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

// Axis-aligned bounds of the vertices the faces use (unreferenced vertices do not count: fitting,
// the round trip and previews normalise by this box); without
// faces lo = +inf and hi = -inf.
struct Box3d {
  Vec3d lo{INFINITY, INFINITY, INFINITY}, hi{-INFINITY, -INFINITY, -INFINITY};
  double longest_side() const { return std::max({hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2]}); }
  double diagonal() const {
    return std::sqrt((hi[0] - lo[0]) * (hi[0] - lo[0]) + (hi[1] - lo[1]) * (hi[1] - lo[1]) + (hi[2] - lo[2]) * (hi[2] - lo[2]));
  }
};

inline Box3d face_bounds(const TriMesh& mesh) {
  Box3d b;
  for (const Tri& t : mesh.faces)
    for (int32_t v : t)
      for (int a = 0; a < 3; ++a) {
        b.lo[a] = std::min(b.lo[a], mesh.vertices[size_t(v)][a]);
        b.hi[a] = std::max(b.hi[a], mesh.vertices[size_t(v)][a]);
      }
  return b;
}

}  // namespace genudc
