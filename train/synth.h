// Procedural furniture-like meshes, so that a category-specific dataset exists on any machine.
//
// Each shape is a union of parts (boxes and cylinders: legs, seats, backs, slats, tops, aprons,
// stretchers, arm rests, pedestals, shelves) with proportions and part counts drawn from a seeded Rng.
// Parts may overlap (UDC fitting handles self-intersecting unions). Units are metres, y is up, the
// shape stands on y = 0 and is roughly centred on x = z = 0. Same (category, seed) => same mesh.
#pragma once
#include <cstdint>
#include <string>
#include <vector>

#include "tensor/rng.h"
#include "udc/mesh.h"

namespace genudc {

// The categories synth_shape knows: "chair", "table", "stool", "bench", "shelf".
const std::vector<std::string>& synth_categories();

// One shape of `category`; throws std::invalid_argument naming the known categories otherwise.
TriMesh synth_shape(const std::string& category, Rng& rng);

// Shape i of a dataset: seeded by (seed, i) alone, so shape i does not depend on how many shapes
// are generated or in which order.
TriMesh synth_shape_indexed(const std::string& category, uint64_t seed, int64_t index);

// --- primitives (exposed for tests) ---
// Axis-aligned box [lo, hi] (12 triangles, outward winding).
void add_box(TriMesh& mesh, const Vec3d& lo, const Vec3d& hi);
// Cylinder along `axis` (0 = x, 1 = y, 2 = z) from `base` to base + length * e_axis, closed caps,
// `segments` sides (>= 3, outward winding).
void add_cylinder(TriMesh& mesh, const Vec3d& base, int axis, double length, double radius, int segments);

}  // namespace genudc
