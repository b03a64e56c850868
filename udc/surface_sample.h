// Area-weighted, seeded surface sampling of a triangle mesh (metrics, round-trip Chamfer).
#pragma once
#include <array>
#include <vector>

#include "mesh.h"
#include "tensor/rng.h"

namespace genudc {

using Vec3f = std::array<float, 3>;

// n points uniformly distributed over the surface area (a triangle is picked with probability
// proportional to its area, then a uniform barycentric point). Optionally returns the face of each
// point. Throws std::invalid_argument for a mesh with zero total area.
std::vector<Vec3f> sample_surface(const TriMesh& mesh, int n, Rng& rng, std::vector<int>* face_of_point = nullptr);

}  // namespace genudc
