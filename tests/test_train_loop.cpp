// Training loop: loss falls, --resume is bitwise identical to an uninterrupted run, checkpoints are
// validated, latent statistics round-trip. Data: boxes drawn as UDC grids (no fitting needed).
#include <catch2/catch.hpp>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <unistd.h>

#include "nn/checkpoint.h"
#include "tensor/fileio.h"
#include "tensor/kernels/bf16.h"
#include "tensor/rng.h"
#include "tensor/safetensors.h"
#include "train/toy_grids.h"
#include "train/trainer.h"
#include "train_test_util.h"

using namespace genudc;
namespace fs = std::filesystem;

namespace {

std::vector<UdcGrid> box_dataset(int X, int count, uint64_t seed) { return random_box_grids(X, count, seed); }

RunConfig tiny_config() {
  RunConfig c = train_test::tiny_model_config();
  c.data.holdout_fraction = 0.2;
  for (StageConfig* s : {&c.vae, &c.diffusion, &c.refiner}) {
    s->steps = 6;
    s->batch_size = 2;
    s->lr = 2e-3f;
    s->warmup_steps = 2;
    s->checkpoint_every = 4;
  }
  c.ddpm.latent_copies = 2;
  return c;
}

std::string fresh_dir(const std::string& name) {
  const fs::path p = fs::temp_directory_path() / ("genudc_test_train_" + name + "_" + std::to_string(::getpid()));
  fs::remove_all(p);
  return p.string();
}

TrainResult run(const std::string& stage, const RunConfig& c, const std::vector<UdcGrid>& data,
                const std::string& dir, int64_t steps, bool resume) {
  TrainOptions o;
  o.run_dir = dir;
  o.steps = steps;
  o.resume = resume;
  o.progress = false;
  return train_stage(stage, c, data, o);
}

}  // namespace

TEST_CASE("train: warm-up, loss log CSV, latent statistics", "[train][loop]") {
  StageConfig s;
  s.lr = 1e-3f;
  s.warmup_steps = 4;
  REQUIRE(warmup_lr(s, 0) == Approx(2.5e-4f));
  REQUIRE(warmup_lr(s, 3) == 1e-3f);
  REQUIRE(warmup_lr(s, 100) == 1e-3f);
  LossRow r;
  r.step = 1;
  r.loss = 0.1f;
  r.lr = 1e-3f;
  r.grad_norm = 2.5f;
  r.extra = {0.1f, 3.0f};
  REQUIRE(loss_log_csv("vae", {r}) == "step,loss,lr,grad_norm,recon,kl\n1,0.100000001,0.00100000005,2.5,0.100000001,3\n");

  Rng rng(2);
  Tensor z = Tensor::uniform({3, 2, 2, 2, 2}, -5, 7, rng);
  const std::vector<float> orig = z.to_vector();
  LatentStats st = LatentStats::of(z);
  st.normalize(z);
  for (float v : z.to_vector()) REQUIRE((v >= -1.0001f && v <= 1.0001f));
  LatentStats back = LatentStats::from_string(st.to_string());
  REQUIRE(back.min == st.min);
  REQUIRE(back.max == st.max);
  back.denormalize(z);
  const std::vector<float> again = z.to_vector();
  for (size_t i = 0; i < orig.size(); ++i) REQUIRE(again[i] == Approx(orig[i]).margin(1e-5));
  REQUIRE_THROWS(LatentStats::from_string("1,2;0"));
  REQUIRE_THROWS(LatentStats::from_string("3;1"));
  // std: unit variance per channel, |z_norm| <= bound, exact round trip through the string.
  Tensor w = Tensor::from_vector({2, 2, 1, 1, 2}, {1, 2, 10, 30, 3, 4, 50, 70});
  const std::vector<float> w0 = w.to_vector();
  LatentStats sd = LatentStats::of(w, "std");
  REQUIRE(sd.mode == "std");
  REQUIRE(sd.mean[0] == Approx(2.5));
  REQUIRE(sd.mean[1] == Approx(40));
  REQUIRE(sd.std[0] == Approx(std::sqrt(1.25)));
  REQUIRE(sd.bound == Approx(1.5 / std::sqrt(1.25)));
  LatentStats sd2 = LatentStats::from_string(sd.to_string());
  REQUIRE(sd2.to_string() == sd.to_string());
  sd2.normalize(w);
  double m = 0, v = 0;
  for (int i : {0, 1, 4, 5}) m += w.to_vector()[size_t(i)] / 4;
  for (int i : {0, 1, 4, 5}) v += (w.to_vector()[size_t(i)] - m) * (w.to_vector()[size_t(i)] - m) / 4;
  REQUIRE(m == Approx(0).margin(1e-6));
  REQUIRE(v == Approx(1));
  for (float x : w.to_vector()) REQUIRE(std::fabs(x) <= sd.bound * 1.0001f);
  sd2.denormalize(w);
  for (size_t i = 0; i < w0.size(); ++i) REQUIRE(w.to_vector()[i] == Approx(w0[i]));
  REQUIRE_THROWS(LatentStats::of(w, "robust"));
  REQUIRE_THROWS(LatentStats::from_string("std;1;0;1"));  // zero std
}

TEST_CASE("train: a short refiner run lowers its loss by 3x", "[train][loop]") {
  const auto data = box_dataset(8, 6, 1);
  RunConfig c = tiny_config();
  c.refiner.steps = 40;
  c.refiner.lr = 1e-2f;
  c.refiner.checkpoint_every = 1000;
  const std::string dir = fresh_dir("refiner");
  TrainResult r = run("refiner", c, data, dir, -1, false);
  REQUIRE(r.log.size() == 40);
  double first = 0, last = 0;
  for (int i = 0; i < 5; ++i) first += r.log[size_t(i)].loss / 5.0;
  for (int i = 35; i < 40; ++i) last += r.log[size_t(i)].loss / 5.0;
  INFO("mean loss of the first 5 steps " << first << ", of the last 5 " << last);
  REQUIRE(last < first / 3);
  REQUIRE(fs::exists(checkpoint_path(dir, "refiner")));
  REQUIRE(read_file_text(loss_csv_path(dir, "refiner")) == loss_log_csv("refiner", r.log));
  fs::remove_all(dir);
}

TEST_CASE("train: --resume continues every stage bit for bit", "[train][loop]") {
  const auto data = box_dataset(8, 5, 2);
  const RunConfig c = tiny_config();
  const std::string a = fresh_dir("straight"), b = fresh_dir("resumed");
  for (const std::string stage : {"vae", "diffusion", "refiner"}) {
    INFO(stage);
    TrainResult straight = run(stage, c, data, a, 6, false);
    run(stage, c, data, b, 3, false);
    REQUIRE_THROWS_WITH(run(stage, c, data, b, 6, false), Catch::Contains("--resume"));
    TrainResult resumed = run(stage, c, data, b, 6, true);
    REQUIRE(resumed.start_step == 3);
    REQUIRE(loss_log_csv(stage, resumed.log) == loss_log_csv(stage, straight.log));
    REQUIRE(read_file_bytes(checkpoint_path(a, stage)) == read_file_bytes(checkpoint_path(b, stage)));
  }
  fs::remove_all(a);
  fs::remove_all(b);
}

TEST_CASE("train: bf16 precision: reproducible, recorded in the checkpoint, fp32 after the stage", "[train][loop][bf16]") {
  const auto data = box_dataset(8, 5, 2);
  RunConfig c = tiny_config();
  const std::string a = fresh_dir("bf16_a"), b = fresh_dir("bf16_b"), f = fresh_dir("bf16_fp32");
  const Precision want = has_avx512_bf16() ? Precision::bf16 : Precision::fp32;  // fp32 fallback elsewhere
  c.vae.precision = c.diffusion.precision = Precision::bf16;  // from the config
  for (const std::string stage : {"vae", "diffusion"}) {
    INFO(stage);
    const TrainResult one = run(stage, c, data, a, 4, false);
    CHECK(compute_precision() == Precision::fp32);
    CHECK(one.precision == want);
    CHECK(nn::read_checkpoint_metadata(checkpoint_path(a, stage)).at("precision") == precision_name(want));
    const TrainResult two = run(stage, c, data, b, 4, false);
    CHECK(loss_log_csv(stage, one.log) == loss_log_csv(stage, two.log));
    CHECK(read_file_bytes(checkpoint_path(a, stage)) == read_file_bytes(checkpoint_path(b, stage)));
    TrainOptions o;  // --precision fp32 overrides the config
    o.run_dir = f, o.steps = 4, o.progress = false, o.precision = Precision::fp32;
    const TrainResult f32 = train_stage(stage, c, data, o);
    CHECK(f32.precision == Precision::fp32);
    if (want == Precision::bf16) CHECK(loss_log_csv(stage, f32.log) != loss_log_csv(stage, one.log));
  }
  for (const std::string& d : {a, b, f}) fs::remove_all(d);
}

TEST_CASE("train: bad checkpoints and mismatched configs are rejected with the file named", "[train][loop]") {
  const auto data = box_dataset(8, 4, 3);
  RunConfig c = tiny_config();
  const std::string dir = fresh_dir("corrupt");
  run("vae", c, data, dir, 2, false);
  const std::string ckpt = checkpoint_path(dir, "vae");
  const std::vector<uint8_t> good = read_file_bytes(ckpt);
  // truncated
  write_file_atomic(ckpt, good.data(), good.size() / 2);
  REQUIRE_THROWS_WITH(run("vae", c, data, dir, 4, true), Catch::Contains(ckpt));
  // a checkpoint of another stage in its place
  write_file_atomic(ckpt, good.data(), good.size());
  run("refiner", c, data, dir, 1, false);
  fs::copy_file(checkpoint_path(dir, "refiner"), ckpt, fs::copy_options::overwrite_existing);
  REQUIRE_THROWS_WITH(run("vae", c, data, dir, 4, true), Catch::Contains(ckpt));
  // a different run config for the same folder
  RunConfig other = c;
  other.model.vae.base_channels = 8;
  REQUIRE_THROWS_WITH(run("vae", other, data, dir, 4, true), Catch::Contains("different config"));
  // data of another resolution
  REQUIRE_THROWS_WITH(run("vae", c, box_dataset(12, 2, 1), dir, 4, true), Catch::Contains("resolution"));
  // resume with nothing to resume
  REQUIRE_THROWS_WITH(run("diffusion", c, data, fresh_dir("empty"), 4, true), Catch::Contains("vae.ckpt"));
  fs::remove_all(dir);
}

TEST_CASE("train: run configs are read strictly, errors name the file and the key", "[train]") {
  auto err = [](const std::string& text) {
    try {
      run_config_from_json_text(text, "run.json");
    } catch (const std::invalid_argument& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  REQUIRE(err(R"({"name": "x"})") == "no error");
  REQUIRE(err(R"({"nmae": "x"})") == "run.json: nmae: unknown key");
  REQUIRE(err(R"({"train": {"vae": {"step": 3}}})") == "run.json: train.vae.step: unknown key");
  REQUIRE(err(R"({"train": {"vea": {}}})") == "run.json: train.vea: unknown key");
  REQUIRE(err(R"({"train": {"vae": {"steps": 2.5}}})") == "run.json: train.vae.steps: expected an integer, got 2.5");
  REQUIRE(err(R"({"train": {"vae": {"batch_size": 4294967296}}})") == "run.json: train.vae.batch_size: out of range: 4294967296");
  REQUIRE(err(R"({"data": {"seed": -1}})") == "run.json: data.seed: out of range: -1");
  REQUIRE(err(R"({"data": {"augment": "yes"}})") ==
          "run.json: data.augment: unknown augmentation 'yes' (known: none, mirror, up-rotations, all)");
  REQUIRE(err(R"({"data": {"augment": 3}})") ==
          "run.json: data.augment: expected \"none\", \"mirror\", \"up-rotations\" or \"all\", got 3");
  REQUIRE(err(R"({"data": {"up_axis": 3}})") == "run.json: data.up_axis: must be 0, 1 or 2");
  REQUIRE(err(R"({"train": {"vae": {"precision": "fp16"}}})") ==
          "run.json: train.vae.precision: precision 'fp16': expected \"fp32\" or \"bf16\"");
  REQUIRE(run_config_from_json_text(R"({"train": {"diffusion": {"precision": "bf16"}}})", "run.json").diffusion.precision ==
          Precision::bf16);
  REQUIRE(err(R"({"sample": {"sampler": 3}})") == "run.json: sample.sampler: expected a string, got 3");
  REQUIRE(err(R"({"sample": {"sampler": "euler"}})") == "run.json: sample.sampler: must be \"ddpm\" or \"ddim\"");
  REQUIRE(err(R"({"sample": {"eta": 1.5}})") == "run.json: sample.eta: must be in [0, 1]");
  {  // eta is written only when set: configs from before it existed re-serialise unchanged
    const RunConfig plain = run_config_from_json_text("{}", "run.json");
    REQUIRE(run_config_to_json_text(plain).find("\"eta\"") == std::string::npos);
    const RunConfig noisy = run_config_from_json_text(R"({"sample": {"eta": 1}})", "run.json");
    REQUIRE(noisy.sample.eta == 1.0);
    REQUIRE(run_config_from_json_text(run_config_to_json_text(noisy), "again.json").sample.eta == 1.0);
  }
  REQUIRE(err(R"({"ddpm": []})") == "run.json: ddpm: expected a JSON object, got []");
  REQUIRE(err(R"({"model": {"resolutoin": 32}})") == "run.json: model.resolutoin: unknown key");
  REQUIRE(err("{").rfind("run.json: invalid JSON", 0) == 0);
  int shipped = 0;  // every config the project ships reads cleanly
  for (const auto& e : std::filesystem::directory_iterator(std::string(GENUDC_SOURCE_DIR) + "/configs"))
    if (e.path().extension() == ".json") {
      INFO(e.path());
      REQUIRE_NOTHROW(load_run_config(e.path().string()));
      ++shipped;
    }
  REQUIRE(shipped >= 4);
}

TEST_CASE("train: --resume with fewer steps than the checkpoint is an error naming both, equal steps do nothing", "[train][loop]") {
  const auto data = box_dataset(8, 4, 3);
  const RunConfig c = tiny_config();
  const std::string dir = fresh_dir("fewer_steps");
  run("vae", c, data, dir, 4, false);
  const std::string ckpt = checkpoint_path(dir, "vae");
  const std::vector<uint8_t> before = read_file_bytes(ckpt);
  REQUIRE_THROWS_WITH(run("vae", c, data, dir, 2, true),
                      Catch::Contains(ckpt) && Catch::Contains("step 4") && Catch::Contains("--steps 2"));
  REQUIRE(read_file_bytes(ckpt) == before);
  const TrainResult same = run("vae", c, data, dir, 4, true);
  REQUIRE(same.start_step == 4);
  REQUIRE(same.log.size() == 4);
  REQUIRE(read_file_bytes(ckpt) == before);
  fs::remove_all(dir);
}

TEST_CASE("train: malformed checkpoint metadata is an error naming the file and the key", "[train][loop]") {
  const auto data = box_dataset(8, 4, 3);
  const RunConfig c = tiny_config();
  const std::string dir = fresh_dir("bad_meta");
  run("vae", c, data, dir, 2, false);
  const std::string ckpt = checkpoint_path(dir, "vae");
  const SafeTensors good = load_safetensors(ckpt);
  struct Case {
    std::string key, value, expect;  // value "" with expect "no": the key is removed
  };
  const std::vector<Case> cases = {{"step", "", "metadata has no 'step'"},
                                   {"step", "abc", "metadata 'step' is not a whole number"},
                                   {"step", "-1", "metadata 'step' is not a whole number"},
                                   {"step", "99999999999999999999999", "metadata 'step' is not a whole number"},
                                   {"rng", "", "metadata has no 'rng'"},
                                   {"rng", "zz", "metadata 'rng'"},
                                   {"loss_log", "", "metadata has no 'loss_log'"},
                                   {"loss_log", "step,loss,lr,grad_norm\nx,1,2,3\ny,1,2,3\n", "metadata 'loss_log'"}};
  for (const Case& k : cases) {
    INFO(k.key << " = '" << k.value << "'");
    SafeTensors bad = good;
    if (k.value.empty())
      bad.metadata.erase(k.key);
    else
      bad.metadata[k.key] = k.value;
    save_safetensors(ckpt, bad);
    REQUIRE_THROWS_AS(run("vae", c, data, dir, 4, true), FileError);
    REQUIRE_THROWS_WITH(run("vae", c, data, dir, 4, true), Catch::StartsWith(ckpt + ": ") && Catch::Contains(k.expect));
  }
  // The diffusion stage reads the VAE checkpoint's step for its latent cache.
  SafeTensors no_step = good;
  no_step.metadata.erase("step");
  save_safetensors(ckpt, no_step);
  REQUIRE_THROWS_WITH(run("diffusion", c, data, dir, 2, false),
                      Catch::StartsWith(ckpt + ": ") && Catch::Contains("metadata has no 'step'"));
  fs::remove_all(dir);
}
