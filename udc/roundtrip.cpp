#include "roundtrip.h"

#include <algorithm>
#include <chrono>
#include <cmath>

#include "fit.h"

namespace genudc {

namespace {
double ms_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
}
}  // namespace

RoundTripResult roundtrip(const TriMesh& mesh, int X, int n_points, uint64_t seed, ExtractOptions options) {
  RoundTripResult r;
  r.X = X;
  r.faces_in = int64_t(mesh.faces.size());
  auto t0 = std::chrono::steady_clock::now();
  const UdcGrid grid = fit_udc(mesh, X);
  r.fit_ms = ms_since(t0);
  t0 = std::chrono::steady_clock::now();
  options.grid_units = false;
  const TriMesh out = extract_mesh(grid, options);
  r.extract_ms = ms_since(t0);
  r.faces_out = int64_t(out.faces.size());
  r.vertices_out = int64_t(out.vertices.size());
  r.flagged_edges = grid.flagged_edges();
  Vec3d lo{INFINITY, INFINITY, INFINITY}, hi{-INFINITY, -INFINITY, -INFINITY};
  for (const Tri& t : mesh.faces)
    for (int32_t v : t)
      for (int a = 0; a < 3; ++a) {
        lo[a] = std::min(lo[a], mesh.vertices[size_t(v)][a]);
        hi[a] = std::max(hi[a], mesh.vertices[size_t(v)][a]);
      }
  r.longest_side = std::max({hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2]});
  r.diagonal = std::sqrt((hi[0] - lo[0]) * (hi[0] - lo[0]) + (hi[1] - lo[1]) * (hi[1] - lo[1]) +
                         (hi[2] - lo[2]) * (hi[2] - lo[2]));
  t0 = std::chrono::steady_clock::now();
  if (out.faces.empty()) {
    r.chamfer.l1_ab = r.chamfer.l1_ba = r.chamfer.l2_ab = r.chamfer.l2_ba = INFINITY;
  } else {
    r.chamfer = chamfer_point_to_surface(mesh, out, n_points, seed);
  }
  r.distance_ms = ms_since(t0);
  return r;
}

}  // namespace genudc
