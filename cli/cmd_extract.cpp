// `genudc extract FILE.udc -o OUT.obj|OUT.ply [--orient] [--postprocess] [--shape-diagonal]
// [--units input|grid]`: .udc -> triangle mesh.
#include <cstdio>
#include <memory>

#include "command.h"
#include "udc/extract.h"
#include "udc/mesh_io.h"
#include "udc/postprocess.h"
#include "udc/udc_file.h"

namespace genudc {
namespace {

struct ExtractCmdOptions {
  std::string input, output, units = "input";
  bool orient = false, postprocess = false, shape_diagonal = false;
};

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
  const TriMesh mesh = extract_mesh(grid, eo);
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
  cmd.add_option("--units", o->units, "Output units: input (the fitted mesh's) or grid")
      ->check(CLI::IsMember({"input", "grid"}));
  cmd.callback([o] { run_extract(*o); });
});

}  // namespace
}  // namespace genudc
