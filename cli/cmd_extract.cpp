// `genudc extract FILE.udc -o OUT.obj|OUT.ply [--orient] [--postprocess] [--shape-diagonal]
// [--units input|grid] [--smooth N] [--smooth-method laplace|taubin] [--decimate RATIO]`: .udc ->
// triangle mesh, optionally smoothed and decimated on OpenMesh's half-edge mesh (udc/mesh_processing.h).
#include <cstdio>
#include <memory>

#include "command.h"
#include "udc/extract.h"
#include "udc/mesh_io.h"
#include "udc/mesh_processing.h"
#include "udc/postprocess.h"
#include "udc/udc_file.h"

namespace genudc {
namespace {

struct ExtractCmdOptions {
  std::string input, output, units = "input", smooth_method = "laplace";
  bool orient = false, postprocess = false, shape_diagonal = false;
  int smooth = 0;        // smoothing iterations (Laplace or Taubin)
  double decimate = 1;   // fraction of the triangles to keep
};

void report_split(const MeshProcessStats& s) {
  if (s.split_faces > 0 || s.flipped_faces > 0)
    std::printf("  (half-edge view: %lld non-manifold faces kept apart and fixed, %lld attached reversed)\n",
                (long long)s.split_faces, (long long)s.flipped_faces);
}

void run_extract(const ExtractCmdOptions& o) {
  UdcGrid grid = load_udc(o.input);
  if (o.postprocess) {
    const PostprocessStats ps = postprocess_flags(grid);
    std::printf("postprocess: %lld dangling quads removed, %lld hole quads added\n", (long long)ps.removed,
                (long long)ps.added);
  }
  ExtractOptions eo;
  eo.orient = o.orient;
  eo.shape_diagonal = o.shape_diagonal;
  eo.grid_units = (o.units == "grid");
  TriMesh mesh = extract_mesh(grid, eo);
  if (o.smooth > 0) {
    const bool taubin = o.smooth_method == "taubin";
    const MeshProcessStats s = smooth_mesh(mesh, o.smooth, taubin ? Smoothing::taubin : Smoothing::laplace);
    if (taubin)
      std::printf("smooth: %d Taubin iterations (lambda %g, mu %g)\n", o.smooth, kTaubinLambda, kTaubinMu);
    else
      std::printf("smooth: %d Laplacian iterations (OpenMesh)\n", o.smooth);
    report_split(s);
  }
  if (o.decimate < 1) {
    const MeshProcessStats s = decimate_mesh(mesh, o.decimate);
    std::printf("decimate: %lld -> %lld triangles (OpenMesh quadric)\n", (long long)s.faces_before,
                (long long)s.faces_after);
    report_split(s);
  }
  write_mesh(o.output, mesh);
  std::printf("%s: %zu vertices, %zu triangles (%s units) -> %s\n", o.input.c_str(), mesh.vertices.size(),
              mesh.faces.size(), o.units.c_str(), o.output.c_str());
}

CommandRegistrar reg("extract", "Extract the triangle mesh of a .udc file", [](CLI::App& cmd) {
  auto o = std::make_shared<ExtractCmdOptions>();
  cmd.add_option("input", o->input, ".udc file")->required();
  cmd.add_option("-o,--out", o->output, "Output mesh (.obj or .ply)")->required();
  cmd.add_flag("--orient", o->orient, "Consistent face orientation per connected component (outwards)");
  cmd.add_flag("--postprocess", o->postprocess, "Remove dangling quads and fill small holes in F first");
  cmd.add_flag("--shape-diagonal", o->shape_diagonal, "Split each quad along its shorter diagonal");
  cmd.add_option("--smooth", o->smooth,
                 "Smoothing iterations (uniform weights; boundary and non-manifold vertices stay)")
      ->check(CLI::Range(0, 10000));
  cmd.add_option("--smooth-method", o->smooth_method,
                 "laplace (OpenMesh's Laplace smoother, shrinks) or taubin (lambda|mu, keeps the size)")
      ->check(CLI::IsMember({"laplace", "taubin"}));
  cmd.add_option("--decimate", o->decimate, "Keep this fraction of the triangles (OpenMesh quadric decimation), in (0, 1]")
      ->check(CLI::Range(1e-9, 1.0));
  cmd.add_option("--units", o->units, "Output units: input (the fitted mesh's) or grid")
      ->check(CLI::IsMember({"input", "grid"}));
  cmd.callback([o] { run_extract(*o); });
});

}  // namespace
}  // namespace genudc
