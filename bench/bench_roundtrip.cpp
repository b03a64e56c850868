// `genudc bench roundtrip [MESH_OR_DIR...] [-r 64] [--points 50000] [--json FILE]`: the round trip
// (udc/roundtrip.h) of every mesh as a markdown table — normal consistency, F-score at 0.5 and 1 cell,
// Chamfer-L1 in cells, sharp-edge Chamfer (unit diagonal^2) and F-score (NDC), the output's mesh quality and the fit time (median CPU ms of the thread over
// --repeats warm fits) — followed by the median, p10 and p90 over the meshes. Default meshes: every
// file in <repo>/../shared/data/meshes. Run with --threads 1 for the fit times of one thread.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <nlohmann/json.hpp>

#include "bench/timing.h"
#include "cli/command.h"
#include "tensor/fileio.h"
#include "tensor/json_text.h"
#include "udc/batch.h"
#include "udc/fit.h"
#include "udc/mesh_io.h"
#include "udc/roundtrip.h"

namespace genudc {
namespace {

struct BenchRoundTripOptions {
  std::vector<std::string> inputs;
  std::string json;
  int resolution = 64, points = 50000, repeats = 5;
  double thin_shell = 0, thick_shell = 0, qef_cutoff = kFitQefCutoff;
  int optimize = 0;  // FitOptions::optimize_rounds
  uint64_t seed = 1;
  bool orient = false, shape_diagonal = false;
};

// q-quantile by the lower nearest rank: sorted[floor(q (n - 1))] (p90 of the round-trip tests).
double quantile(std::vector<double> v, double q) {
  v.erase(std::remove_if(v.begin(), v.end(), [](double x) { return std::isnan(x); }), v.end());  // undefined ECD
  if (v.empty()) return NAN;
  std::sort(v.begin(), v.end());
  return v[size_t(q * double(v.size() - 1))];
}

void run_bench_roundtrip(BenchRoundTripOptions o) {
  if (o.inputs.empty()) {
    const std::filesystem::path exe = std::filesystem::read_symlink("/proc/self/exe");
    o.inputs.push_back((exe.parent_path().parent_path().parent_path() / "shared/data/meshes").string());
  }
  const std::vector<std::string> files = collect_mesh_inputs(o.inputs);
  ExtractOptions eo;
  eo.orient = o.orient;
  eo.shape_diagonal = o.shape_diagonal;
  FitOptions fo;
  fo.thin_shell_cells = o.thin_shell;
  fo.thick_shell_cells = o.thick_shell;
  fo.qef_cutoff = o.qef_cutoff;
  fo.optimize_rounds = o.optimize;
  std::printf("round trip at %d^3, %d samples each way, seed %d%s%s; CD-L1 in cells (longest side / X), "
              "F at 0.5 / 1 cell (1 / transform scale), fit = median thread CPU ms of %d warm fits, thin / thick shells %g / %g cells, QEF cut-off %g, V optimisation rounds %d\n\n",
              o.resolution, o.points, int(o.seed), o.orient ? ", --orient" : "",
              o.shape_diagonal ? ", --shape-diagonal" : "", o.repeats, o.thin_shell, o.thick_shell, o.qef_cutoff,
              o.optimize);
  // With thin/thick shells on, the exact fit is timed too, alternating with it (a ratio on a loaded machine).
  const bool shells = o.thin_shell > 0 || o.thick_shell > 0;
  std::printf("| mesh | faces | NC | F@0.5 | F@1 | CD-L1 | ECD | EF1 | comp. | bnd. edges | n.m. edges | n.m. verts | fit ms |%s\n",
              shells ? " exact fit ms |" : "");
  std::printf("|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|%s\n", shells ? "---:|" : "");
  enum { kNc, kF05, kF1, kCd, kEcd, kEf, kFit, kFitExact, kCols };
  std::vector<double> col[kCols];
  nlohmann::json rows = nlohmann::json::array();
  UdcGrid grid;
  for (const std::string& path : files) {
    const TriMesh mesh = read_mesh(path);
    const RoundTripResult r = roundtrip(mesh, o.resolution, o.points, o.seed, eo, fo);
    const UdcTransform t = normalization_for(mesh, o.resolution);
    double fit = 0, fit_exact = NAN;
    for (int pass = 0; pass < (shells ? 2 : 1); ++pass) {
      FitOptions use = fo;
      if (pass == 1) use.thin_shell_cells = use.thick_shell_cells = 0;  // the exact fit
      (pass == 0 ? fit : fit_exact) = bench::median_timing(o.repeats, bench::CpuClock::thread, [&] {
                                        fit_udc_into(mesh, o.resolution, t, grid, nullptr, use);
                                      }).cpu_ms;
    }
    const MeshQuality& q = r.quality;
    const std::string name = std::filesystem::path(path).filename().string();
    std::printf("| %s | %zu | %.4f | %.4f | %.4f | %.4f | %.2e | %.4f | %lld | %lld | %lld | %lld | %.2f |",
                name.c_str(), mesh.faces.size(), r.nc(), r.f_half_cell(), r.f_one_cell(), r.l1_cells(),
                r.edge_chamfer(), r.edge_f(), (long long)q.components,
                (long long)q.boundary_edges, (long long)q.non_manifold_edges, (long long)q.non_manifold_vertices, fit);
    if (shells) std::printf(" %.2f |", fit_exact);
    std::printf("\n");
    std::fflush(stdout);
    const double vals[kCols] = {r.nc(), r.f_half_cell(), r.f_one_cell(), r.l1_cells(), r.edge_chamfer(), r.edge_f(), fit,
                                fit_exact};
    for (int c = 0; c < kCols; ++c) col[c].push_back(vals[c]);
    nlohmann::json row = {{"file", path},
                          {"faces", mesh.faces.size()},
                          {"normal_consistency", r.nc()},
                          {"fscore_half_cell", r.f_half_cell()},
                          {"fscore_one_cell", r.f_one_cell()},
                          {"chamfer_l1_cells", r.l1_cells()},
                          {"edge_chamfer_unit_diag2", json_number_or_null(r.edge_chamfer())},
                          {"edge_fscore", r.edge_f()},
                          {"components", q.components},
                          {"boundary_edges", q.boundary_edges},
                          {"non_manifold_edges", q.non_manifold_edges},
                          {"non_manifold_vertices", q.non_manifold_vertices},
                          {"inconsistent_edges", q.inconsistent_edges},
                          {"fit_cpu_ms", fit},
                          {"nc_breakdown", nc_breakdown_json(r)}};
    if (shells) row["fit_cpu_ms_exact"] = fit_exact;
    if (o.orient) row["normal_consistency_oriented"] = r.nc_oriented();
    rows.push_back(row);
  }
  nlohmann::json summary;
  for (const auto& [label, qv] : {std::pair<const char*, double>{"median", 0.5}, {"p10", 0.1}, {"p90", 0.9}}) {
    double s[kCols];
    for (int c = 0; c < kCols; ++c) s[c] = quantile(col[c], qv);
    std::printf("| **%s** (%zu meshes) | | %.4f | %.4f | %.4f | %.4f | %.2e | %.4f | | | | | %.2f |", label,
                files.size(), s[kNc], s[kF05], s[kF1], s[kCd], s[kEcd], s[kEf], s[kFit]);
    if (shells) std::printf(" %.2f |", s[kFitExact]);
    std::printf("\n");
    summary[label] = {{"normal_consistency", s[kNc]}, {"fscore_half_cell", s[kF05]}, {"fscore_one_cell", s[kF1]},
                      {"chamfer_l1_cells", s[kCd]},   {"edge_chamfer_unit_diag2", json_number_or_null(s[kEcd])},
                      {"edge_fscore", s[kEf]},        {"fit_cpu_ms", s[kFit]}};
    if (shells) summary[label]["fit_cpu_ms_exact"] = s[kFitExact];
  }
  if (!o.json.empty()) {
    nlohmann::json j = {{"resolution", o.resolution}, {"points", o.points}, {"seed", o.seed},
                        {"orient", o.orient},         {"shape_diagonal", o.shape_diagonal}, {"thin_shell_cells", o.thin_shell},
                        {"thick_shell_cells", o.thick_shell},    {"qef_cutoff", o.qef_cutoff}, {"optimize_rounds", o.optimize},
                        {"meshes", rows},             {"summary", summary}};
    write_file_atomic(o.json, json_text(j, 2) + "\n");
  }
}

CommandRegistrar reg("bench", "roundtrip",
                     "Round-trip fidelity per mesh: normal consistency, F-score, Chamfer, mesh quality, fit time",
                     [](CLI::App& cmd) {
                       auto o = std::make_shared<BenchRoundTripOptions>();
                       cmd.add_option("inputs", o->inputs, "Mesh files or folders (default: the bundled meshes)");
                       cmd.add_option("-r,--resolution", o->resolution, "Grid resolution X")->check(CLI::Range(2, 512));
                       cmd.add_option("--points", o->points, "Samples per direction")->check(CLI::PositiveNumber);
                       cmd.add_option("--seed", o->seed, "Sampling seed");
                       cmd.add_option("--repeats", o->repeats, "Warm fits timed per mesh")->check(CLI::PositiveNumber);
                       cmd.add_flag("--orient", o->orient, "Orient the extracted faces consistently");
                       cmd.add_flag("--shape-diagonal", o->shape_diagonal, "Split quads along the shorter diagonal");
                       add_shell_options(cmd, o->thin_shell, o->thick_shell);
                       add_qef_cutoff_option(cmd, o->qef_cutoff);
                       add_optimize_v_option(cmd, o->optimize);
                       cmd.add_option("--json", o->json, "Write the table to this JSON file");
                       add_threads_option(cmd);
                       cmd.callback([o] { run_bench_roundtrip(*o); });
                     });

}  // namespace
}  // namespace genudc
