#include "roundtrip.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <nlohmann/json.hpp>

#include "fit.h"

namespace genudc {

namespace {
double ms_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
}
nlohmann::json bins_json(const NcBreakdown& b) {
  nlohmann::json share = nlohmann::json::array(), loss = nlohmann::json::array();
  for (int d = 0; d < b.distance_bins; ++d) {
    nlohmann::json s = nlohmann::json::array(), l = nlohmann::json::array();
    for (int c = 0; c < kNcCosBins; ++c) s.push_back(b.share_at(d, c)), l.push_back(b.loss_at(d, c));
    share.push_back(s), loss.push_back(l);
  }
  return {{"share", share}, {"loss", loss}};
}
}  // namespace

nlohmann::json nc_breakdown_json(const RoundTripResult& r) {
  nlohmann::json d = nlohmann::json::array();
  for (const FScore& f : r.surface.fscore) d.push_back(f.threshold / r.cell);
  return {{"cos_edges", std::vector<double>(kNcCosEdges, kNcCosEdges + 3)},
          {"distance_edges_cells", d},
          {"input_to_output", bins_json(r.surface.nc_ab_bins)},
          {"output_to_input", bins_json(r.surface.nc_ba_bins)}};
}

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
