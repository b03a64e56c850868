// `genudc export --run RUN_DIR -o MODEL_DIR [--check-data UDC_DIR]`: a training run folder -> a model
// folder to ship (train/pipeline.h): config.json and weights-only safetensors (the diffusion's EMA
// weights). With --check-data it also records check.json, the figures the test suite checks the
// shipped model against: the flagged edges per sample after the clean-up over 32 samples (mean and
// standard deviation), and the point clouds (256 points, normalised) of 8 shapes of UDC_DIR for the
// upright test of 4 samples (seed 1).
#include <algorithm>
#include <cmath>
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

constexpr int kCheckSamples = 32;  // for the flagged edges' mean and spread (seed 1, batch 8)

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

// n shapes (seed 1, batch b), each with its pieces below kSmallPieceRelative removed.
std::vector<UdcGrid> check_shapes(const Pipeline& p, int n, int b) {
  GenerateOptions g;
  g.n = n;
  g.seed = 1;
  g.batch = b;
  g.progress = false;
  std::vector<UdcGrid> shapes = generate(p, g);
  for (UdcGrid& s : shapes) remove_small_components(s, kSmallPieceRelative);
  return shapes;
}

// check.json: the flagged edges per sample over 32 samples (mean, standard deviation: the test bounds
// the mean of its own 4 by them, whatever noise they came from), the uprightness of 4 samples (seed 1)
// against clouds of 8 training shapes.
void write_check(const std::string& model_dir, const std::string& data_dir) {
  const Pipeline p = load_pipeline(model_dir);
  double sum = 0, sum2 = 0;
  const std::vector<UdcGrid> many = check_shapes(p, kCheckSamples, 8);
  for (const UdcGrid& s : many) {
    const double f = double(s.flagged_edges());
    sum += f, sum2 += f * f;
  }
  const double mean = sum / kCheckSamples;
  const double sd = std::sqrt(std::max(0.0, (sum2 - kCheckSamples * mean * mean) / (kCheckSamples - 1)));
  std::vector<PointCloud> gen;
  for (const UdcGrid& s : check_shapes(p, 4, 4)) gen.push_back(cloud_of(s, 2048));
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
  const nlohmann::json j = {{"n", 4}, {"seed", 1}, {"flagged_edges_samples", kCheckSamples},
                            {"flagged_edges_mean", mean}, {"flagged_edges_sd", sd}, {"upright_measured", upright},
                            {"min_upright", std::max(0.0, upright - 0.25)}, {"reference_clouds", clouds}};
  write_file_atomic(model_dir + "/check.json", json_text(j, -1) + "\n");
  std::printf("wrote %s/check.json: flagged edges %.1f +- %.1f over %d samples, upright %.2f on 4\n",
              model_dir.c_str(), mean, sd, kCheckSamples, upright);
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
