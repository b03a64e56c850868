// Fault injection through the real `genudc` binary: SIGKILL during dataset and checkpoint
// writes, a file-size limit (RLIMIT_FSIZE, a full disk without root), a read-only output folder.
// Each case asserts the exit status, a one-line message naming the file, and what is left on disk:
// old outputs intact, nothing half-written under a real name, no visible temporary.
#include <catch2/catch.hpp>

#include <cmath>
#include <cstring>
#include <filesystem>
#include <random>

#include <nlohmann/json.hpp>

#include "genudc_run.h"
#include "nn/checkpoint.h"
#include "nn/vae.h"
#include "tensor/rng.h"
#include "tensor/safetensors.h"
#include "tensor/fileio.h"
#include "train/run_config.h"
#include "train_test_util.h"
#include "udc/batch.h"
#include "udc/mesh_io.h"
#include "udc/udc_file.h"
#include "udc_test_util.h"

using namespace genudc;
using namespace genudc_run;
using udc_test::TempDir;
namespace fs = std::filesystem;

namespace {

RunOptions as_nobody() {
  RunOptions o;
  o.drop_root = true;
  return o;
}

RunOptions with_fsize_limit(rlim_t bytes) {
  RunOptions o;
  o.fsize_limit = bytes;
  return o;
}

// A tiny VAE training in `d` (run.json, data/ with two 8^3 grids); returns its command line
// (`genudc train vae ... --out d/run`).
std::vector<std::string> tiny_training(const TempDir& d, int64_t steps, int64_t checkpoint_every) {
  RunConfig cfg = train_test::tiny_model_config();
  cfg.vae.steps = steps;
  cfg.vae.batch_size = 1;
  cfg.vae.warmup_steps = 1;
  cfg.vae.checkpoint_every = checkpoint_every;
  write_file_atomic(d.file("run.json"), run_config_to_json_text(cfg));
  fs::create_directories(d.file("data"));
  for (int s = 0; s < 2; ++s) {
    UdcGrid g = make_empty_grid(8);
    g.F[g.at(s, 3, 3, 3)] = 1;
    save_udc(d.file("data/g" + std::to_string(s) + ".udc"), g);
  }
  return {"train", "vae", "--data", d.file("data"), "--config", d.file("run.json"), "--out", d.file("run"),
          "--threads", "1"};
}

size_t occurrences(const std::string& s, const std::string& word) {
  size_t n = 0;
  for (size_t at = s.find(word); at != std::string::npos; at = s.find(word, at + 1)) ++n;
  return n;
}

}  // namespace

TEST_CASE("faults: a file-size limit fails every kind of write with one line naming the file, nothing left", "[faults]") {
  TempDir d;
  const std::string mesh = d.write("tet.obj", tetra_obj());
  // .udc (safetensors): a 32^3 grid is ~400 KB, the limit 4 KB
  const Run fit = run_genudc({"fit", mesh, "-o", d.file("out"), "-r", "32", "-q"}, with_fsize_limit(4096));
  REQUIRE(fit.exit_code != 0);
  REQUIRE_THAT(fit.err, Catch::Contains(d.file("out/tet.udc")) && Catch::Contains("file too large"));
  REQUIRE(lines(fit.err) == 1);
  REQUIRE(listing(d.file("out")).empty());

  // a mesh (OBJ) from a good .udc
  REQUIRE(run_genudc({"fit", mesh, "-o", d.file("grids"), "-r", "16", "-q"}).exit_code == 0);
  const Run ex = run_genudc({"extract", d.file("grids/tet.udc"), "-o", d.file("tet_out.obj")}, with_fsize_limit(64));
  REQUIRE(ex.exit_code == 1);
  REQUIRE_THAT(ex.err, Catch::Contains(d.file("tet_out.obj")) && Catch::Contains("file too large"));
  REQUIRE(lines(ex.err) == 1);
  REQUIRE(listing(d.path) == std::vector<std::string>{"grids", "grids/tet.udc", "out", "tet.obj"});

  // a checkpoint (the run's small config.json fits, the checkpoint does not)
  const std::vector<std::string> train = tiny_training(d, 5, 1);
  const Run tr = run_genudc(train, with_fsize_limit(8192));
  REQUIRE(tr.exit_code == 1);
  REQUIRE_THAT(tr.err, Catch::Contains(d.file("run/vae.ckpt")) && Catch::Contains("file too large"));
  INFO(tr.err);
  REQUIRE(occurrences(tr.err, "error") == 1);  // above it: the progress bar of step 1
  REQUIRE(tr.err.rfind("genudc train: error: ") == tr.err.rfind('\n', tr.err.size() - 2) + 1);
  for (const std::string& name : listing(d.file("run"))) REQUIRE(name.find("ckpt") == std::string::npos);
}

TEST_CASE("faults: a read-only output folder is one clear error, nothing written", "[faults]") {
  TempDir d;
  fs::permissions(d.path, fs::perms::all);  // the unprivileged child must read the input
  const std::string mesh = d.write("tet.obj", tetra_obj());
  fs::create_directory(d.file("ro"));
  fs::permissions(d.file("ro"), fs::perms::owner_read | fs::perms::owner_exec | fs::perms::group_read |
                                    fs::perms::group_exec | fs::perms::others_read | fs::perms::others_exec);
  const Run r = run_genudc({"fit", mesh, "-o", d.file("ro"), "-r", "8", "-q"}, as_nobody());
  REQUIRE(r.exit_code != 0);
  REQUIRE(r.exit_code != 125);
  REQUIRE_THAT(r.err, Catch::Contains(d.file("ro/tet.udc")) && Catch::Contains("Permission denied"));
  REQUIRE(lines(r.err) == 1);
  REQUIRE(listing(d.file("ro")).empty());
  fs::permissions(d.file("ro"), fs::perms::owner_all);
}

TEST_CASE("faults: SIGKILL during a dataset write leaves every .udc whole and no visible temporary", "[faults]") {
  TempDir d;
  for (int i = 0; i < 6; ++i) d.write("m" + std::to_string(i) + ".obj", tetra_obj());
  const std::string out = d.file("out");
  REQUIRE(run_genudc({"fit", d.path.string(), "-o", out, "-r", "48", "-q"}).exit_code == 0);
  std::mt19937 gen(12);
  int kills = 0;
  for (int round = 0; round < 6; ++round) {
    // rewrite the same outputs, killed at a random moment once the process is running
    const auto t0 = std::chrono::steady_clock::now();
    RunOptions o;
    o.kill_when = [&] { return std::chrono::steady_clock::now() - t0 > std::chrono::milliseconds(5); };
    o.kill_after_ms = std::uniform_real_distribution<double>(0, 150)(gen);
    const Run r = run_genudc({"fit", d.path.string(), "-o", out, "-r", "48", "-q"}, o);
    kills += r.killed;
    require_no_visible_temporary(out);
    for (const std::string& name : listing(out))
      if (name[0] != '.') REQUIRE_NOTHROW(load_udc((fs::path(out) / name).string()));
    // and the next scan (what `train --data` reads) sees exactly the six grids
    REQUIRE(collect_mesh_inputs({d.path.string()}).size() == 6);
  }
  REQUIRE(kills > 0);
}

TEST_CASE("faults: SIGKILL during checkpoint writes leaves a loadable checkpoint that --resume continues", "[faults]") {
  TempDir d;
  const std::vector<std::string> args = tiny_training(d, 400, 1);  // a checkpoint write at every step
  const std::string run = d.file("run"), ckpt = d.file("run/vae.ckpt");
  std::mt19937 gen(5);
  for (int round = 0; round < 3; ++round) {
    RunOptions o;
    o.kill_when = [&] { return fs::exists(ckpt); };
    o.kill_after_ms = std::uniform_real_distribution<double>(0, 60)(gen);
    std::vector<std::string> a = args;
    if (round > 0) a.push_back("--resume");
    const Run r = run_genudc(a, o);
    REQUIRE(r.killed);
    require_no_visible_temporary(run);
    const nn::Metadata m = nn::read_checkpoint_metadata(ckpt);
    REQUIRE(nn::metadata_int(m, "step", ckpt) >= 1);
  }
  const int64_t step = nn::metadata_int(nn::read_checkpoint_metadata(ckpt), "step", ckpt);
  std::vector<std::string> a = args;
  for (const char* x : {"--resume", "--steps"}) a.push_back(x);
  a.push_back(std::to_string(step + 2));
  const Run done = run_genudc(a);
  INFO(done.err);
  REQUIRE(done.exit_code == 0);
  REQUIRE(nn::metadata_int(nn::read_checkpoint_metadata(ckpt), "step", ckpt) == step + 2);
}

TEST_CASE("faults: genudc info validates a checkpoint before listing it", "[faults]") {
  TempDir d;
  const RunConfig cfg = train_test::tiny_model_config();
  Rng rng(1);
  nn::Vae vae(cfg.model, rng);
  const std::string ok = d.file("ok.ckpt");
  nn::save_checkpoint(ok, vae, {{"config", nn::model_config_to_string(cfg.model)}, {"stage", "vae"}});
  REQUIRE(run_genudc({"info", ok}).exit_code == 0);

  // a NaN weight, written past the writers (which refuse it)
  std::vector<uint8_t> bytes = read_file_bytes(ok);
  uint64_t hlen = 0;
  for (int i = 0; i < 8; ++i) hlen |= uint64_t(bytes[size_t(i)]) << (8 * i);
  const nlohmann::json header = nlohmann::json::parse(bytes.begin() + 8, bytes.begin() + 8 + long(hlen));
  const std::string first = header.begin().key() == "__metadata__" ? std::next(header.begin()).key() : header.begin().key();
  const float nan = std::nanf("");
  std::memcpy(bytes.data() + 8 + hlen + header[first]["data_offsets"][0].get<uint64_t>(), &nan, 4);
  write_file_atomic(d.file("nan.ckpt"), bytes.data(), bytes.size());
  // a missing tensor; a wrong stage
  const SafeTensors st = load_safetensors(ok);
  SafeTensors missing, stage;
  missing.metadata = stage.metadata = st.metadata;
  stage.metadata["stage"] = "refiner";
  for (const auto& [name, t] : st.tensors()) {
    if (name != first) missing.add(name, t.dtype, t.shape, t.bytes.data());
    stage.add(name, t.dtype, t.shape, t.bytes.data());
  }
  save_safetensors(d.file("missing.ckpt"), missing);
  save_safetensors(d.file("stage.ckpt"), stage);
  for (const auto& [file, problem] : std::vector<std::pair<std::string, std::string>>{
           {"nan.ckpt", "non-finite"}, {"missing.ckpt", "missing tensor '" + first + "'"}, {"stage.ckpt", "tensor"}}) {
    const Run r = run_genudc({"info", d.file(file)});
    INFO(r.err);
    REQUIRE(r.exit_code == 1);
    REQUIRE(lines(r.err) == 1);
    REQUIRE_THAT(r.err, Catch::Contains(d.file(file)) && Catch::Contains(problem));
  }
}
