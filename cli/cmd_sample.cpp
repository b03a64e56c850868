// `genudc sample (--model MODEL_DIR | --run RUN_DIR) --n N -o DIR [--sampler ddpm|ddim] [--steps S] [--eta E]
// [--seed S] [--postprocess] [--min-component R] [--precision fp32|bf16]`: generated shapes as .udc files and extracted OBJ
// meshes (grid units, oriented per component). MODEL_DIR is a shipped model folder (models/, genudc
// export), RUN_DIR a training run folder.
#include <cstdio>
#include <filesystem>
#include <memory>

#include "command.h"
#include "tensor/distributed.h"
#include "train/generate.h"
#include "udc/components.h"
#include "udc/extract.h"
#include "udc/mesh_io.h"
#include "udc/png.h"
#include "udc/postprocess.h"
#include "udc/render.h"
#include "udc/text.h"
#include "udc/udc_file.h"

namespace {

struct SampleCliOptions {
  genudc::GenerateOptions gen;
  std::string run, model, out;
  bool postprocess = false, trajectory = false;
  double min_component = 0.05;
  std::optional<genudc::Precision> precision;
};

// The grid after the options' clean-up.
genudc::UdcGrid cleaned(const genudc::UdcGrid& s, const SampleCliOptions& o, int64_t* removed) {
  genudc::UdcGrid g = s;
  g.source = "genudc sample " + o.gen.dir;
  if (o.postprocess) genudc::postprocess_flags(g);
  if (o.min_component > 0) *removed += genudc::remove_small_components(g, o.min_component);
  return g;
}

genudc::TriMesh mesh_of(const genudc::UdcGrid& g) {
  genudc::ExtractOptions eo;
  eo.orient = true;
  eo.grid_units = true;
  return genudc::extract_mesh(g, eo);
}

// One PNG strip per sample: its decoded x0 estimate at each recorded timestep, labelled with t.
void write_trajectory(const genudc::Trajectory& tr, const SampleCliOptions& o, const std::string& path) {
  constexpr int kCell = 160;
  std::vector<genudc::TriMesh> meshes;
  int64_t removed = 0;
  for (const genudc::UdcGrid& f : tr.frames) meshes.push_back(mesh_of(cleaned(f, o, &removed)));
  genudc::RgbImage img = genudc::render_grid_image(meshes, int(meshes.size()), 1, kCell);
  const uint8_t ink[3] = {0, 0, 0};
  for (size_t i = 0; i < tr.t.size(); ++i) genudc::draw_text(img, int(i) * kCell + 6, 6, "T=" + std::to_string(tr.t[i]), ink, 2);
  genudc::write_png(path, img.width, img.height, 3, img.rgb.data());
}

void run_sample(SampleCliOptions o) {
  if (o.run.empty() == o.model.empty()) throw std::invalid_argument("give exactly one of --model and --run");
  o.gen.dir = o.model.empty() ? o.run : o.model;
  const genudc::PrecisionScope precision(o.precision.value_or(genudc::Precision::fp32));
  o.gen.trajectory_frames = o.trajectory ? 10 : 0;
  // Under MPI each rank generates and writes a contiguous share of the batches (OUTDIR: a folder every
  // rank can write); rank 0 reports the totals.
  const genudc::dist::Range share = genudc::dist::my_share((o.gen.n + o.gen.batch - 1) / o.gen.batch);
  o.gen.first_batch = int(share.first);
  o.gen.last_batch = int(share.last);
  std::vector<genudc::Trajectory> trajectories;
  std::vector<genudc::UdcGrid> shapes;
  genudc::dist::agree([&] { shapes = genudc::generate(o.gen, nullptr, &trajectories); });
  std::filesystem::create_directories(o.out);
  int64_t faces = 0, empty = 0, removed = 0;
  for (size_t i = 0; i < shapes.size(); ++i) {
    const genudc::UdcGrid& s = shapes[i];
    const genudc::UdcGrid g = cleaned(s, o, &removed);
    const std::string base = (std::filesystem::path(o.out) / s.name).string();
    genudc::save_udc(base + ".udc", g);
    if (i < trajectories.size()) write_trajectory(trajectories[i], o, base + "_trajectory.png");
    const genudc::TriMesh m = mesh_of(g);
    faces += int64_t(m.faces.size());
    if (m.faces.empty()) {
      ++empty;  // nothing to write as a mesh
      continue;
    }
    genudc::write_mesh(base + ".obj", m);
  }
  const std::vector<double> counts = genudc::dist::all_gather(std::vector<double>{double(shapes.size()), double(faces), double(empty), double(removed)});
  double total[4] = {0, 0, 0, 0};
  for (size_t i = 0; i < counts.size(); ++i) total[i % 4] += counts[i];
  std::printf("wrote %lld samples to %s (.udc + .obj), %lld triangles in all, %lld empty", (long long)total[0], o.out.c_str(),
              (long long)total[1], (long long)total[2]);
  if (o.min_component > 0)
    std::printf(", %lld quads in pieces < %g x the largest removed", (long long)total[3], o.min_component);
  std::printf("\n");
}

genudc::CommandRegistrar reg("sample", "Generate shapes from a shipped model or a training run: .udc files and OBJ meshes",
                             [](CLI::App& cmd) {
                               auto o = std::make_shared<SampleCliOptions>();
                               cmd.add_option("--model", o->model, "Model folder (models/NAME, genudc export)");
                               cmd.add_option("--run", o->run, "Run folder (genudc train --out)");
                               cmd.add_option("--n", o->gen.n, "Number of shapes")->check(CLI::PositiveNumber);
                               cmd.add_option("-o,--out", o->out, "Output folder")->required();
                               cmd.add_option("--sampler", o->gen.sampler, "ddpm (all T steps) | ddim (default: the config's)")
                                   ->check(CLI::IsMember({"ddpm", "ddim"}));
                               cmd.add_option("--steps", o->gen.steps, "DDIM steps (default: the config's)")
                                   ->check(CLI::PositiveNumber);
                               cmd.add_option("--eta", o->gen.eta,
                                              "DDIM noise: 0 deterministic, 1 stochastic like DDPM (default: the config's)")
                                   ->check(CLI::Range(0.0, 1.0));
                               cmd.add_option("--seed", o->gen.seed, "Seed");
                               cmd.add_option("--batch", o->gen.batch, "Shapes per network evaluation")
                                   ->check(CLI::PositiveNumber);
                               cmd.add_flag("--postprocess", o->postprocess,
                                            "Remove dangling quads and fill small holes (udc/postprocess.h)");
                               cmd.add_option("--min-component", o->min_component,
                                              "Remove surface pieces smaller than this fraction of the largest "
                                              "(by area; 0 keeps everything)")
                                   ->check(CLI::Range(0.0, 1.0))
                                   ->capture_default_str();
                               cmd.add_flag("--trajectory", o->trajectory,
                                            "Also write NAME_trajectory.png: the decoded x0 estimate at 10 timesteps, "
                                            "noise to shape");
                               genudc::add_threads_option(cmd);
                               genudc::add_precision_option(cmd, o->precision, "fp32");
                               cmd.callback([o] { run_sample(*o); });
                             });

}  // namespace
