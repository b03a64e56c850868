// Fit -> extract -> distance to the input: the fidelity measure of the UDC representation, shared by
// `genudc roundtrip`, `genudc bench roundtrip` and the tests. Besides Chamfer: normal consistency,
// F-scores at 0.5 and 1 grid cell (udc/surface_metrics.h, same samples), sharp-edge Chamfer and F-score
// (udc/edge_metrics.h, lengths in input bounding-box diagonals, as NDC) and the output's mesh quality.
#pragma once
#include <cstdint>
#include <nlohmann/json_fwd.hpp>

#include "extract.h"
#include "fit.h"
#include "mesh.h"
#include "surface_distance.h"
#include "surface_metrics.h"

namespace genudc {

struct RoundTripResult {
  int X = 0;
  int64_t faces_in = 0, faces_out = 0, vertices_out = 0, flagged_edges = 0;
  double fit_ms = 0, extract_ms = 0, distance_ms = 0;
  double longest_side = 0, diagonal = 0;  // of the input's bounding box, input units
  double cell = 0;                        // one grid cell in input units (1 / transform scale)
  ChamferResult chamfer;                  // input units
  // Normal consistency (unoriented; oriented = signed cos, meaningful with ExtractOptions::orient)
  // and F-scores at 0.5 and 1 cell (fscore[0], fscore[1]); input = reference (recall side).
  SurfaceComparison surface;
  MeshQuality quality;  // of the extracted mesh
  double nc() const { return surface.nc(); }
  double nc_oriented() const { return surface.nc_oriented(); }
  double f_half_cell() const { return surface.fscore.at(0).f(); }
  double f_one_cell() const { return surface.fscore.at(1).f(); }
  // Sharp edges as NDC reports them, lengths in units of the input's bounding-box diagonal.
  double edge_chamfer() const { return surface.edges.ecd; }
  double edge_f() const { return surface.edges.f(); }
  // Chamfer-L1 in cells of this resolution (longest side / X) and in cells of 64^3 (longest side / 64).
  double l1_cells() const { return chamfer.l1() / (longest_side / X); }
  double l1_cells64() const { return chamfer.l1() / (longest_side / 64); }
  // Normalised to a unit bounding-box diagonal: Chamfer-L1 and squared Chamfer (sum of both means).
  double l1_diag() const { return chamfer.l1() / diagonal; }
  double l2_diag() const { return chamfer.l2() / (diagonal * diagonal); }
};

// Where 1 - nc() lies (SurfaceComparison::nc_ab_bins / nc_ba_bins) as JSON: {"cos_edges",
// "distance_edges_cells", "input_to_output" / "output_to_input": {"share", "loss"}: one row of
// kNcCosBins per distance bin}.
nlohmann::json nc_breakdown_json(const RoundTripResult& r);

// `n_points` seeded samples per direction; extraction in input units with `options`.
RoundTripResult roundtrip(const TriMesh& mesh, int X, int n_points, uint64_t seed, ExtractOptions options = {},
                          const FitOptions& fit = {});

}  // namespace genudc
