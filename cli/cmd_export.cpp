// `genudc export --run RUN_DIR -o MODEL_DIR [--check-data UDC_DIR]`: a training run folder -> a model
// folder to ship (train/pipeline.h): config.json and weights-only safetensors (the diffusion's EMA
// weights). With --check-data it also records check.json, the figures the test suite checks the
// shipped model against: 4 samples (seed 1), their mean flagged edges after the clean-up, and the
// point clouds (256 points, normalised) of 8 shapes of UDC_DIR for the upright test.
#include <cstdio>
#include <memory>
#include <nlohmann/json.hpp>

#include "command.h"
#include "eval/pointcloud.h"
#include "eval/shape_quality.h"
#include "tensor/fileio.h"
#include "tensor/json_text.h"
#include "tensor/rng.h"
#include "train/generate.h"
#include "udc/components.h"
#include "udc/extract.h"
#include "udc/surface_sample.h"

namespace {

using namespace genudc;

struct ExportOptions {
  std::string run, out, check_data;
};

// The normalised point cloud of a shape after the clean-up genudc sample applies.
PointCloud cloud_of(const UdcGrid& g, int points) {
  Rng rng(1);
  ExtractOptions eo;
  eo.grid_units = true;  // the clouds are normalised: the grid's own transform does not matter
  PointCloud pc = sample_surface(extract_mesh(g, eo), points, rng);
  normalize_cloud(pc, Normalization::paper, true);
  return pc;
}

void write_check(const std::string& model_dir, const std::string& data_dir) {
  const Pipeline p = load_pipeline(model_dir);
  GenerateOptions g;
  g.n = 4;
  g.seed = 1;
  g.batch = 4;
  g.progress = false;
  const std::vector<UdcGrid> shapes = generate(p, g);
  double flagged = 0;
  std::vector<PointCloud> gen;
  for (const UdcGrid& s : shapes) {
    UdcGrid grid = s;
    remove_small_components(grid, kSmallPieceRelative);
    flagged += double(grid.flagged_edges()) / double(shapes.size());
    gen.push_back(cloud_of(grid, 2048));
  }
  const std::vector<UdcGrid> data = load_udc_folder(data_dir);
  std::vector<PointCloud> ref;
  nlohmann::json clouds = nlohmann::json::array();
  for (size_t i = 0; i < data.size() && ref.size() < 8; i += std::max<size_t>(1, data.size() / 8)) {
    UdcGrid grid = data[i];
    remove_small_components(grid, kSmallPieceRelative);
    ref.push_back(cloud_of(grid, 256));
    nlohmann::json c = nlohmann::json::array();
    for (const Vec3f& q : ref.back()) c.push_back({std::round(q[0] * 1e4f) / 1e4f, std::round(q[1] * 1e4f) / 1e4f, std::round(q[2] * 1e4f) / 1e4f});
    clouds.push_back(c);
  }
  const double upright = upright_fraction(gen, ref, p.cfg.data.up_axis);
  const nlohmann::json j = {{"n", 4}, {"seed", 1}, {"mean_flagged_edges", flagged}, {"upright_measured", upright},
                            {"min_upright", std::max(0.0, upright - 0.25)}, {"reference_clouds", clouds}};
  write_file_atomic(model_dir + "/check.json", json_text(j, -1) + "\n");
  std::printf("wrote %s/check.json: mean flagged edges %.1f, upright %.2f on 4 samples\n", model_dir.c_str(), flagged, upright);
}

genudc::CommandRegistrar reg("export", "Write a model folder (weights only, EMA diffusion) from a training run",
                             [](CLI::App& cmd) {
                               auto o = std::make_shared<ExportOptions>();
                               cmd.add_option("--run", o->run, "Run folder (genudc train --out)")->required();
                               cmd.add_option("-o,--out", o->out, "Model folder to write")->required();
                               cmd.add_option("--check-data", o->check_data,
                                              "Training .udc folder: also write check.json for the test suite");
                               genudc::add_threads_option(cmd);
                               cmd.callback([o] {
                                 genudc::export_pipeline(o->run, o->out);
                                 std::printf("wrote model folder %s from %s\n", o->out.c_str(), o->run.c_str());
                                 if (!o->check_data.empty()) write_check(o->out, o->check_data);
                               });
                             });

}  // namespace
