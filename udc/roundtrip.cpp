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

RoundTripResult roundtrip(const TriMesh& mesh, int X, int n_points, uint64_t seed, ExtractOptions options,
                          const FitOptions& fit) {
  RoundTripResult r;
  r.X = X;
  r.faces_in = int64_t(mesh.faces.size());
  auto t0 = std::chrono::steady_clock::now();
  const UdcGrid grid = fit_udc(mesh, X, nullptr, fit);
  r.fit_ms = ms_since(t0);
  t0 = std::chrono::steady_clock::now();
  options.grid_units = false;
  const TriMesh out = extract_mesh(grid, options);
  r.extract_ms = ms_since(t0);
  r.faces_out = int64_t(out.faces.size());
  r.vertices_out = int64_t(out.vertices.size());
  r.flagged_edges = grid.flagged_edges();
  const Box3d box = face_bounds(mesh);
  r.longest_side = box.longest_side();
  r.diagonal = box.diagonal();
  t0 = std::chrono::steady_clock::now();
  r.cell = 1.0 / grid.transform.scale;
  if (out.faces.empty()) {
    r.chamfer.l1_ab = r.chamfer.l1_ba = r.chamfer.l2_ab = r.chamfer.l2_ba = INFINITY;
    r.surface.chamfer = r.chamfer;
    r.surface.fscore = {FScore{0.5 * r.cell}, FScore{r.cell}};
  } else {
    r.surface = compare_surfaces(mesh, out, n_points, seed, {0.5 * r.cell, r.cell}, r.diagonal);
    r.chamfer = r.surface.chamfer;
  }
  r.quality = mesh_quality(out);
  r.distance_ms = ms_since(t0);
  return r;
}

}  // namespace genudc
