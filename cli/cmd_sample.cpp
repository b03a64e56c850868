// `genudc sample --run RUN_DIR --n N -o DIR [--sampler ddpm|ddim] [--steps S] [--seed S] [--postprocess]`:
// generated shapes as .udc files and extracted OBJ meshes (grid units, oriented per component).
#include <cstdio>
#include <filesystem>
#include <memory>

#include "command.h"
#include "train/sample.h"
#include "udc/extract.h"
#include "udc/mesh_io.h"
#include "udc/postprocess.h"
#include "udc/udc_file.h"

namespace {

struct SampleCliOptions {
  genudc::GenerateOptions gen;
  std::string out;
  bool postprocess = false;
};

void run_sample(const SampleCliOptions& o) {
  const std::vector<genudc::GridSample> shapes = genudc::generate(o.gen);
  std::filesystem::create_directories(o.out);
  int64_t faces = 0, empty = 0;
  for (const genudc::GridSample& s : shapes) {
    genudc::UdcGrid g;
    g.X = s.X;
    g.F = s.F;
    g.V = s.V;
    g.source = "genudc sample --run " + o.gen.run_dir;
    if (o.postprocess) genudc::postprocess_flags(g);
    const std::string base = (std::filesystem::path(o.out) / s.name).string();
    genudc::save_udc(base + ".udc", g);
    genudc::ExtractOptions eo;
    eo.orient = true;
    eo.grid_units = true;
    genudc::TriMesh m = genudc::extract_mesh(g, eo);
    faces += int64_t(m.faces.size());
    if (m.faces.empty()) {
      ++empty;  // nothing to write as a mesh
      continue;
    }
    genudc::write_mesh(base + ".obj", m);
  }
  std::printf("wrote %zu samples to %s (.udc + .obj), %lld triangles in all, %lld empty\n", shapes.size(),
              o.out.c_str(), (long long)faces, (long long)empty);
}

genudc::CommandRegistrar reg("sample", "Generate shapes from a trained run: .udc files and extracted OBJ meshes",
                             [](CLI::App& cmd) {
                               auto o = std::make_shared<SampleCliOptions>();
                               cmd.add_option("--run", o->gen.run_dir, "Run folder (genudc train --out)")->required();
                               cmd.add_option("--n", o->gen.n, "Number of shapes")->check(CLI::PositiveNumber);
                               cmd.add_option("-o,--out", o->out, "Output folder")->required();
                               cmd.add_option("--sampler", o->gen.sampler, "ddpm (all T steps) | ddim (default: the config's)")
                                   ->check(CLI::IsMember({"ddpm", "ddim"}));
                               cmd.add_option("--steps", o->gen.steps, "DDIM steps (default: the config's)")
                                   ->check(CLI::PositiveNumber);
                               cmd.add_option("--seed", o->gen.seed, "Seed");
                               cmd.add_option("--batch", o->gen.batch, "Shapes per network evaluation")
                                   ->check(CLI::PositiveNumber);
                               cmd.add_flag("--postprocess", o->postprocess,
                                            "Remove dangling quads and fill small holes (udc/postprocess.h)");
                               genudc::add_threads_option(cmd);
                               cmd.callback([o] { run_sample(*o); });
                             });

}  // namespace
