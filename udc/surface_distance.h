// Exact point-to-surface distances (closest point on any triangle, through an AABB tree) and the
// round-trip Chamfer distance built on them: points sampled on one mesh, distances to the other
// mesh's surface (not to its samples), both directions.
#pragma once
#include <array>
#include <cstdint>
#include <memory>
#include <vector>

#include "mesh.h"
#include "surface_sample.h"

namespace genudc {

// Barycentric weights (of a, b, c; non-negative, summing to 1) of the point of triangle (a, b, c)
// closest to p. A degenerate triangle gives its corner nearest to p.
std::array<double, 3> closest_point_barycentric(const Vec3d& p, const Vec3d& a, const Vec3d& b, const Vec3d& c);

// Closest-point queries against a fixed triangle mesh. Build O(F log F), query ~O(log F).
class SurfaceDistance {
 public:
  explicit SurfaceDistance(const TriMesh& mesh);  // keeps a reference: `mesh` must outlive this
  ~SurfaceDistance();
  double distance_squared(const Vec3d& p) const;
  // The same, and the index of the closest triangle in *face (-1 for a mesh without faces; on a tie,
  // the first one the search meets).
  double closest_face(const Vec3d& p, int32_t* face) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

struct ChamferResult {
  // Means over the samples, in the meshes' units: a -> b (points on a, surface b) and b -> a.
  double l1_ab = 0, l1_ba = 0;  // mean distance
  double l2_ab = 0, l2_ba = 0;  // mean squared distance
  double l1() const { return 0.5 * (l1_ab + l1_ba); }  // Chamfer-L1: mean of the two directions
  double l2() const { return l2_ab + l2_ba; }          // squared Chamfer: sum of the two means
};

// n points (seeded) on each mesh; parallel over points (OpenMP, static schedule: deterministic).
ChamferResult chamfer_point_to_surface(const TriMesh& a, const TriMesh& b, int n, uint64_t seed);

}  // namespace genudc
