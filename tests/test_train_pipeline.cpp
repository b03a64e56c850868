// Model folders and diagnosis: a trained tiny run exported to a model folder samples the same shapes
// bit for bit; the diagnosis counts what it claims to count; old run folders stay readable.
#include <catch2/catch.hpp>

#include <algorithm>
#include <filesystem>
#include <unistd.h>

#include "tensor/fileio.h"
#include "train/diagnose.h"
#include "train/pipeline.h"
#include "train/generate.h"
#include "train/toy_grids.h"
#include "train/trainer.h"
#include "train_test_util.h"

using namespace genudc;
namespace fs = std::filesystem;

namespace {

RunConfig tiny_config() {  // a few steps per stage
  RunConfig c = train_test::tiny_model_config();
  for (StageConfig* s : {&c.vae, &c.diffusion, &c.refiner}) {
    s->steps = 4;
    s->batch_size = 2;
    s->lr = 2e-3f;
    s->warmup_steps = 2;
  }
  c.sample.steps = 5;
  return c;
}

std::string fresh_dir(const std::string& name) {
  const fs::path p = fs::temp_directory_path() / ("genudc_test_pipeline_" + name + "_" + std::to_string(::getpid()));
  fs::remove_all(p);
  return p.string();
}

// A trained tiny run folder (all three stages).
std::string trained_run(const std::vector<UdcGrid>& data) {
  const std::string dir = fresh_dir("run");
  TrainOptions o;
  o.run_dir = dir;
  o.progress = false;
  for (const char* stage : {"vae", "diffusion", "refiner"}) train_stage(stage, tiny_config(), data, o);
  return dir;
}

}  // namespace

TEST_CASE("pipeline: an exported model folder samples the run's shapes bit for bit", "[train][pipeline]") {
  const std::vector<UdcGrid> data = random_box_grids(8, 6, 4);
  const std::string run = trained_run(data), model = fresh_dir("model");
  export_pipeline(run, model);
  for (const char* stage : {"vae", "diffusion", "refiner"}) {
    INFO(stage);
    REQUIRE(fs::file_size(fs::path(model) / (std::string(stage) + ".safetensors")) <
            fs::file_size(checkpoint_path(run, stage)) / 2);  // no AdamW state
  }
  const Pipeline p = load_pipeline(model);
  REQUIRE(p.model_folder);
  GenerateOptions g;
  g.n = 3;
  g.batch = 2;
  g.seed = 9;
  g.progress = false;
  g.dir = run;
  const std::vector<UdcGrid> a = generate(g);
  g.dir = model;
  const std::vector<UdcGrid> b = generate(g);
  REQUIRE(a.size() == 3);
  for (size_t i = 0; i < a.size(); ++i) {
    REQUIRE(a[i].F == b[i].F);
    REQUIRE(a[i].V == b[i].V);
  }
  // Trajectories: 4 frames per sample, t descending, the last frame is the sample itself (DDIM ends
  // with x = x0 exactly).
  g.trajectory_frames = 4;
  std::vector<Trajectory> tr;
  const std::vector<UdcGrid> c = generate(load_pipeline(model), g, nullptr, &tr);
  REQUIRE(tr.size() == 3);
  for (size_t i = 0; i < tr.size(); ++i) {
    REQUIRE(tr[i].frames.size() == 4);
    REQUIRE(std::is_sorted(tr[i].t.rbegin(), tr[i].t.rend()));
    REQUIRE(tr[i].t.back() == 0);
    REQUIRE(tr[i].frames.back().F == c[i].F);
    REQUIRE(tr[i].frames.back().V == c[i].V);
    REQUIRE(c[i].F == a[i].F);  // recording the trajectory does not change the samples
  }
  REQUIRE_THROWS_WITH(export_pipeline(model, fresh_dir("again")), Catch::Contains("already a model folder"));
  fs::remove(fs::path(model) / "refiner.safetensors");
  REQUIRE_THROWS_WITH(load_pipeline(model), Catch::Contains("refiner.safetensors"));
  REQUIRE_THROWS_WITH(load_pipeline(fresh_dir("nothing")), Catch::Contains("config.json"));
  fs::remove_all(run);
  fs::remove_all(model);
}

TEST_CASE("pipeline: diagnosis counts edges and vertices of the shapes it is given", "[train][pipeline]") {
  const std::vector<UdcGrid> data = random_box_grids(8, 5, 6);
  const std::string run = trained_run(data);
  const Pipeline p = load_pipeline(run);
  const VaeDiagnosis v = diagnose_vae(p, data, false);
  int64_t flagged = 0;
  for (const UdcGrid& s : data)
    for (uint8_t f : s.F) flagged += f;
  REQUIRE(v.shapes == 5);
  REQUIRE(v.true_pos + v.false_neg == flagged);
  REQUIRE(v.iou >= 0.0);
  REQUIRE(v.iou <= 1.0);
  REQUIRE(v.iou == Approx(double(v.true_pos) / double(v.true_pos + v.false_pos + v.false_neg)));
  const auto zero = std::find(v.thresholds.begin(), v.thresholds.end(), 0.0f);
  REQUIRE(zero != v.thresholds.end());
  REQUIRE(v.iou_at[size_t(zero - v.thresholds.begin())] == Approx(v.iou));
  const RefinerDiagnosis r = diagnose_refiner(p, data, false);
  REQUIRE(r.shapes == 5);
  REQUIRE(r.vertices > 0);
  REQUIRE(r.vertex_error.median >= 0.0);
  REQUIRE(r.vertex_error.p90 <= std::sqrt(3.0));  // a vertex stays inside its cube
  REQUIRE(r.normal_consistency.median <= 1.0);
  const LatentDiagnosis l = diagnose_latents(p, data, 4, 1, false);
  REQUIRE(l.data_mean.size() == 2);
  REQUIRE(l.sample_std.size() == 2);
  for (double m : l.data_mean) REQUIRE(std::fabs(m) <= 1.0);  // normalised to [-1, 1]
  fs::remove_all(run);
}

TEST_CASE("pipeline: a run folder written before a defaulted key existed still resumes", "[train][pipeline]") {
  const std::vector<UdcGrid> data = random_box_grids(8, 4, 2);
  const std::string dir = fresh_dir("oldcfg");
  TrainOptions o;
  o.run_dir = dir;
  o.progress = false;
  o.steps = 2;
  train_stage("vae", tiny_config(), data, o);
  const std::string cfg = (fs::path(dir) / "config.json").string();
  std::string text = read_file_text(cfg);
  const size_t key = text.find("\"f_threshold\"");
  REQUIRE(key != std::string::npos);
  const size_t from = text.rfind('\n', key) + 1;
  text.erase(from, text.find('\n', key) + 1 - from);  // as written before sample.f_threshold existed
  REQUIRE(text.find("\"sampler\"") > from);  // it was not the object's last key: the JSON stays valid
  write_file_atomic(cfg, text);
  o.steps = 3;
  o.resume = true;
  REQUIRE(train_stage("vae", tiny_config(), data, o).steps == 3);
  fs::remove_all(dir);
}
