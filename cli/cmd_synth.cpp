// `genudc synth --category chair --n 64 -o DIR [--seed S]`: procedural furniture meshes as OBJ.
#include <cstdio>
#include <filesystem>
#include <memory>

#include "command.h"
#include "tensor/progress.h"
#include "train/synth.h"
#include "udc/mesh_io.h"

namespace {

struct SynthOptions {
  std::string category = "chair";
  int n = 16;
  std::string out;
  uint64_t seed = 1;
};

void run_synth(const SynthOptions& o) {
  {
    genudc::Rng probe(0);
    genudc::synth_shape(o.category, probe);  // an unknown category fails before anything is written
  }
  std::filesystem::create_directories(o.out);
  genudc::Progress bar("synth " + o.category, o.n);
  for (int i = 0; i < o.n; ++i) {
    genudc::TriMesh m = genudc::synth_shape_indexed(o.category, o.seed, i);
    char name[64];
    std::snprintf(name, sizeof name, "%s_%04d.obj", o.category.c_str(), i);
    genudc::write_mesh((std::filesystem::path(o.out) / name).string(), m);
    bar.tick();
  }
  bar.finish();
  std::printf("wrote %d %s meshes to %s\n", o.n, o.category.c_str(), o.out.c_str());
}

genudc::CommandRegistrar reg("synth", "Procedural furniture-like meshes (OBJ) for a category-specific dataset",
                             [](CLI::App& cmd) {
                               auto o = std::make_shared<SynthOptions>();
                               std::string cats;
                               for (const auto& c : genudc::synth_categories()) cats += (cats.empty() ? "" : "|") + c;
                               cmd.add_option("--category", o->category, cats)->required();
                               cmd.add_option("--n", o->n, "Number of meshes")->check(CLI::PositiveNumber);
                               cmd.add_option("-o,--out", o->out, "Output folder")->required();
                               cmd.add_option("--seed", o->seed, "Seed (shape i depends on (seed, i) only)");
                               cmd.callback([o] { run_synth(*o); });
                             });

}  // namespace
