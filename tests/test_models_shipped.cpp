// The shipped models (models/NAME, train/pipeline.h): each loads, samples a few shapes offline and
// reaches the figures recorded in its check.json when it was exported (the mean flagged edges of its 4
// samples within 3.5 standard errors of the mean recorded over 32 samples: a statement on the
// distribution, not on the exact noise; every sample non-empty, upright against the recorded
// reference clouds).
#include <catch2/catch.hpp>

#include <cmath>
#include <filesystem>
#include <nlohmann/json.hpp>

#include "eval/pointcloud.h"
#include "eval/shape_quality.h"
#include "tensor/fileio.h"
#include "tensor/rng.h"
#include "train/generate.h"
#include "udc/components.h"
#include "udc/extract.h"
#include "udc/surface_sample.h"

using namespace genudc;
namespace fs = std::filesystem;

TEST_CASE("models: every shipped model loads, samples and reaches its recorded figures", "[models]") {
  const fs::path root = fs::path(GENUDC_SOURCE_DIR) / "models";
  int models = 0;
  for (const auto& e : fs::directory_iterator(root)) {
    if (!fs::exists(e.path() / "config.json")) continue;
    ++models;
    INFO(e.path());
    const nlohmann::json check = nlohmann::json::parse(read_file_text((e.path() / "check.json").string()));
    const Pipeline p = load_pipeline(e.path().string());
    REQUIRE(p.model_folder);
    GenerateOptions g;
    g.n = check.at("n").get<int>();
    g.seed = check.at("seed").get<uint64_t>();
    g.batch = g.n;
    g.progress = false;
    const std::vector<UdcGrid> shapes = generate(p, g);
    REQUIRE(int(shapes.size()) == g.n);
    double flagged = 0;
    std::vector<PointCloud> clouds;
    for (const UdcGrid& s : shapes) {
      UdcGrid grid = s;
      remove_small_components(grid, kSmallPieceRelative);
      const int64_t f = grid.flagged_edges();
      REQUIRE(f > 0);
      flagged += double(f) / double(shapes.size());
      Rng rng(1);
      PointCloud pc = sample_surface(extract_mesh(grid), 2048, rng);
      normalize_cloud(pc, Normalization::paper, true);
      clouds.push_back(pc);
    }
    const double mean = check.at("flagged_edges_mean").get<double>(), sd = check.at("flagged_edges_sd").get<double>();
    CHECK(std::abs(flagged - mean) <= 3.5 * sd / std::sqrt(double(g.n)));
    if (check.contains("reference_clouds")) {  // upright against a few training shapes' clouds
      std::vector<PointCloud> ref;
      for (const auto& c : check.at("reference_clouds")) {
        PointCloud pc;
        for (const auto& q : c) pc.push_back({q.at(0).get<float>(), q.at(1).get<float>(), q.at(2).get<float>()});
        ref.push_back(pc);
      }
      CHECK(upright_fraction(clouds, ref, p.cfg.data.up_axis) >= check.at("min_upright").get<double>());
    }
  }
  REQUIRE(models >= 1);
}
