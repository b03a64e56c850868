// `genudc roundtrip MESH [-r 64] [--json FILE]`: fit -> extract -> point-to-surface Chamfer distance
// to the input (100k points per direction), normal consistency (oriented too with --orient), F-scores
// at 0.5 and 1 cell, sharp-edge Chamfer and F-score (NDC), the output's mesh quality, and timings.
#include <cstdio>
#include <memory>
#include <nlohmann/json.hpp>

#include "command.h"
#include "tensor/fileio.h"
#include "tensor/json_text.h"
#include "udc/mesh_io.h"
#include "udc/roundtrip.h"

namespace genudc {
namespace {

struct RoundTripOptions {
  std::string mesh, json;
  int resolution = 64, points = 100000;
  double thin_shell = 0, thick_shell = 0, qef_cutoff = kFitQefCutoff;
  int optimize = 0;  // FitOptions::optimize_rounds
  uint64_t seed = 1;
  bool orient = false, shape_diagonal = false;
};

// 1 - NC split by direction, distance (below / above half a cell) and |cos| bin.
void print_nc_breakdown(const RoundTripResult& r) {
  for (const auto& [label, b] : {std::pair<const char*, const NcBreakdown*>{"input -> output", &r.surface.nc_ab_bins},
                                 {"output -> input", &r.surface.nc_ba_bins}}) {
    if (b->distance_bins < 2) continue;
    std::printf("NC loss %s: near |cos| <0.5 %.4f, 0.5-0.9 %.4f, 0.9-0.97 %.4f, >=0.97 %.4f; far (>= 0.5 cell) %.4f"
                " (%.1f %% of the area)\n", label, b->loss_at(0, 0), b->loss_at(0, 1), b->loss_at(0, 2), b->loss_at(0, 3),
                b->loss_from(1), 100 * b->share_from(1));
  }
}

void run_roundtrip(const RoundTripOptions& o) {
  const TriMesh mesh = read_mesh(o.mesh);
  ExtractOptions eo;
  eo.orient = o.orient;
  eo.shape_diagonal = o.shape_diagonal;
  FitOptions fo;
  fo.thin_shell_cells = o.thin_shell;
  fo.thick_shell_cells = o.thick_shell;
  fo.qef_cutoff = o.qef_cutoff;
  fo.optimize_rounds = o.optimize;
  const RoundTripResult r = roundtrip(mesh, o.resolution, o.points, o.seed, eo, fo);
  std::printf("%s  X=%d  faces %lld -> %lld  flagged %lld\n", o.mesh.c_str(), r.X, (long long)r.faces_in,
              (long long)r.faces_out, (long long)r.flagged_edges);
  std::printf("Chamfer-L1 %.4f cells (longest side / %d)  %.4f cells64  %.3e diag;  CD-L2 %.3e diag^2\n",
              r.l1_cells(), r.X, r.l1_cells64(), r.l1_diag(), r.l2_diag());
  const MeshQuality& q = r.quality;
  std::printf("normal consistency %.4f", r.nc());
  if (o.orient) std::printf("  oriented %.4f", r.nc_oriented());
  std::printf(";  F-score@0.5 cell %.4f (P %.4f R %.4f)  F@1 cell %.4f\n", r.f_half_cell(),
              r.surface.fscore[0].precision, r.surface.fscore[0].recall, r.f_one_cell());
  const EdgeComparison& e = r.surface.edges;
  std::printf("sharp edges (NDC, unit diagonal): ECD %.3e  EF1 %.4f (P %.4f R %.4f)  edge samples %lld in, %lld out\n",
              e.ecd, e.f(), e.precision, e.recall, (long long)e.edge_samples_a, (long long)e.edge_samples_b);
  std::printf("output: %lld components, %lld boundary edges, %lld non-manifold edges, %lld non-manifold vertices, "
              "orientation %s (%lld inconsistent edges)\n",
              (long long)q.components, (long long)q.boundary_edges, (long long)q.non_manifold_edges,
              (long long)q.non_manifold_vertices, q.consistently_oriented() ? "consistent" : "inconsistent",
              (long long)q.inconsistent_edges);
  print_nc_breakdown(r);
  std::printf("fit %.2f ms  extract %.2f ms  metrics %.0f ms\n", r.fit_ms, r.extract_ms, r.distance_ms);
  if (!o.json.empty()) {
    auto fscore = [](const FScore& f) {
      return nlohmann::json{{"f", f.f()}, {"precision", f.precision}, {"recall", f.recall}, {"threshold", f.threshold}};
    };
    nlohmann::json j = {{"file", o.mesh},
                        {"resolution", r.X},
                        {"thin_shell_cells", o.thin_shell},
                        {"thick_shell_cells", o.thick_shell},
                        {"qef_cutoff", o.qef_cutoff}, {"optimize_rounds", o.optimize},
                        {"points", o.points},
                        {"faces_in", r.faces_in},
                        {"faces_out", r.faces_out},
                        {"vertices_out", r.vertices_out},
                        {"flagged_edges", r.flagged_edges},
                        {"chamfer_l1_cells", r.l1_cells()},
                        {"chamfer_l1_cells64", r.l1_cells64()},
                        {"chamfer_l1_unit_diag", r.l1_diag()},
                        {"chamfer_l2_unit_diag", r.l2_diag()},
                        {"chamfer_l1_input_units", r.chamfer.l1()},
                        {"chamfer_l2_input_units", r.chamfer.l2()},
                        {"cell_input_units", r.cell},
                        {"normal_consistency", r.nc()},
                        {"normal_consistency_ab", r.surface.nc_ab},
                        {"normal_consistency_ba", r.surface.nc_ba},
                        {"fscore_half_cell", fscore(r.surface.fscore[0])},
                        {"fscore_one_cell", fscore(r.surface.fscore[1])},
                        {"edge_chamfer_unit_diag2", json_number_or_null(e.ecd)},
                        {"edge_fscore", {{"f", e.f()}, {"precision", e.precision}, {"recall", e.recall},
                                         {"threshold_unit_diag", kEdgeFThreshold}}},
                        {"edge_samples_in", e.edge_samples_a},
                        {"edge_samples_out", e.edge_samples_b},
                        {"quality", {{"edges", q.edges},
                                     {"boundary_edges", q.boundary_edges},
                                     {"non_manifold_edges", q.non_manifold_edges},
                                     {"non_manifold_vertices", q.non_manifold_vertices},
                                     {"components", q.components},
                                     {"inconsistent_edges", q.inconsistent_edges},
                                     {"consistently_oriented", q.consistently_oriented()}}},
                        {"fit_ms", r.fit_ms},
                        {"extract_ms", r.extract_ms},
                        {"distance_ms", r.distance_ms}};
    j["nc_breakdown"] = nc_breakdown_json(r);
    if (o.orient) j["normal_consistency_oriented"] = r.nc_oriented();
    write_file_atomic(o.json, json_text(j, 2) + "\n");
  }
}

CommandRegistrar reg("roundtrip", "Fit a mesh, extract it again and measure the Chamfer distance to the input",
                     [](CLI::App& cmd) {
                       auto o = std::make_shared<RoundTripOptions>();
                       cmd.add_option("mesh", o->mesh, "Mesh file (.obj .off .ply .stl)")->required();
                       cmd.add_option("-r,--resolution", o->resolution, "Grid resolution X")
                           ->check(CLI::Range(2, 512));
                       cmd.add_option("--points", o->points, "Sample points per direction")
                           ->check(CLI::PositiveNumber);
                       cmd.add_option("--seed", o->seed, "Sampling seed");
                       cmd.add_flag("--orient", o->orient, "Orient the extracted faces consistently");
                       cmd.add_flag("--shape-diagonal", o->shape_diagonal, "Split quads along the shorter diagonal");
                       add_shell_options(cmd, o->thin_shell, o->thick_shell);
                       add_qef_cutoff_option(cmd, o->qef_cutoff);
                       add_optimize_v_option(cmd, o->optimize);
                       cmd.add_option("--json", o->json, "Write the figures to this JSON file");
                       add_threads_option(cmd);
                       cmd.callback([o] { run_roundtrip(*o); });
                     });

}  // namespace
}  // namespace genudc
