// genudc as a library: fit a mesh to a UDC grid and extract it back, then sample shapes from a
// shipped model. Usage: embed MESH MODEL_DIR OUT_DIR
#include <cstdio>
#include <exception>
#include <string>

#include "train/generate.h"
#include "udc/extract.h"
#include "udc/fit.h"
#include "udc/mesh_io.h"

int main(int argc, char** argv) {
  if (argc != 4) {
    std::fprintf(stderr, "usage: embed MESH MODEL_DIR OUT_DIR\n");
    return 2;
  }
  try {
    const std::string out = argv[3];
    // 1. A mesh -> its UDC grid at 32^3 -> the extracted mesh (in the input's units).
    const genudc::TriMesh mesh = genudc::read_mesh(argv[1]);
    const genudc::UdcGrid grid = genudc::fit_udc(mesh, 32);
    const genudc::TriMesh back = genudc::extract_mesh(grid);
    genudc::write_mesh(out + "/fitted.obj", back);
    std::printf("fit: %zu triangles -> %lld flagged edges -> %zu triangles\n", mesh.faces.size(),
                (long long)grid.flagged_edges(), back.faces.size());
    // 2. Two shapes from a shipped model (DDIM with the model's settings), extracted in grid units.
    genudc::GenerateOptions g;
    g.dir = argv[2];
    g.n = 2;
    g.batch = 2;
    g.steps = 10;
    g.sampler = "ddim";
    g.progress = false;
    for (const genudc::UdcGrid& s : genudc::generate(g)) {
      genudc::ExtractOptions eo;
      eo.grid_units = true;
      const genudc::TriMesh m = genudc::extract_mesh(s, eo);
      if (!m.faces.empty()) genudc::write_mesh(out + "/" + s.name + ".obj", m);
      std::printf("%s: %lld flagged edges, %zu triangles\n", s.name.c_str(), (long long)s.flagged_edges(), m.faces.size());
    }
  } catch (const std::exception& e) {
    std::fprintf(stderr, "embed: %s\n", e.what());
    return 1;
  }
  return 0;
}
