// `genudc render MESH... -o PNG [--grid COLSxROWS] [--size PX]`: shaded previews in one image
// (meshes or .udc grids, extracted).
#include <cmath>
#include <cstdio>
#include <memory>

#include "command.h"
#include "eval/evaluate.h"
#include "udc/png.h"
#include "udc/render.h"

namespace {

struct RenderOptions {
  std::vector<std::string> meshes;
  std::string out, grid;
  int size = 256;
};

void run_render(const RenderOptions& o) {
  using namespace genudc;
  check_png_path(o.out);
  int cols = int(std::ceil(std::sqrt(double(o.meshes.size())))), rows = 0;
  if (!o.grid.empty()) {
    char x = 0, tail = 0;
    if (std::sscanf(o.grid.c_str(), "%d%c%d%c", &cols, &x, &rows, &tail) != 3 || (x != 'x' && x != 'X') || cols < 1 || rows < 1)
      throw std::invalid_argument("--grid must be COLSxROWS, e.g. 4x2 (got '" + o.grid + "')");
  }
  std::vector<TriMesh> meshes;
  for (const std::string& p : o.meshes) meshes.push_back(read_shape_mesh(p));
  const RgbImage img = render_grid_image(meshes, cols, rows, o.size);
  write_png(o.out, img.width, img.height, 3, img.rgb.data());
  std::printf("wrote %s (%dx%d, %zu meshes)\n", o.out.c_str(), img.width, img.height, meshes.size());
}

genudc::CommandRegistrar reg("render", "Render meshes as shaded previews into one PNG grid", [](CLI::App& cmd) {
  auto o = std::make_shared<RenderOptions>();
  cmd.add_option("meshes", o->meshes, "Mesh files (OBJ/OFF/PLY/STL) or .udc grids")->required();
  cmd.add_option("-o,--output", o->out, "Output PNG")->required();
  cmd.add_option("--grid", o->grid, "COLSxROWS (default: a near-square grid)");
  cmd.add_option("--size", o->size, "Cell size in pixels (default 256)")->check(CLI::Range(8, 4096));
  cmd.callback([o] { run_render(*o); });
});

}  // namespace
