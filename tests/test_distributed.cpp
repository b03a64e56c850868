// Data parallelism (docs/distributed.md): the one-process collectives, and, when genudc was built with
// MPI, `mpirun -np 2` against one process: training (losses, checkpoints, the latent cache, resume on
// another rank count), sampling, fit outputs, eval JSON; a killed rank ends the job; a bad file stops all ranks
// with one message. Ranks run with OMP_NUM_THREADS=1 on tiny data: each case takes seconds.
#include <catch2/catch.hpp>
#include <nlohmann/json.hpp>

#include <cstdlib>
#include <filesystem>
#include <string>
#include <sys/wait.h>
#include <vector>

#include "tensor/distributed.h"
#include "tensor/fileio.h"
#include "train/run_config.h"
#include "train/run_folder.h"
#include "train/toy_grids.h"
#include "train_test_util.h"
#include "udc/udc_file.h"
#include "udc_test_util.h"

using namespace genudc;
namespace fs = std::filesystem;

TEST_CASE("distributed: shares cover the items, the ordered shard sums add in shard order", "[dist]") {
  for (int64_t count : {0, 1, 5, 8})
    for (int ranks : {1, 2, 3, 8}) {
      int64_t next = 0;
      for (int r = 0; r < ranks; ++r) {
        const dist::Range s = dist::share(count, r, ranks);
        REQUIRE(s.first == next);
        REQUIRE(s.size() >= count / ranks);
        REQUIRE(s.size() <= count / ranks + 1);
        next = s.last;
      }
      REQUIRE(next == count);
    }
  // Three shards of 2 floats; (0 + 1e8) + 1 + (-1e8) = 0 in float, 1 in exact order-free arithmetic.
  const std::vector<float> shards = {1e8f, 1.0f, 1.0f, 2.0f, -1e8f, 3.0f};
  const std::vector<float> sum = dist::ordered_shard_sum(shards, 2);
  REQUIRE(sum == std::vector<float>{(1e8f + 1.0f) + -1e8f, (1.0f + 2.0f) + 3.0f});
  // Non-blocking sums: the same floats, taken in any order.
  dist::OrderedSums sums(3);
  const size_t first = sums.post(shards, 2), second = sums.post({1.0f, 2.0f, 3.0f}, 1);
  sums.poll();
  REQUIRE(sums.take(second) == std::vector<float>{6.0f});
  REQUIRE(sums.take(first) == sum);
  REQUIRE(dist::size() == 1);  // the test binary is one process
}

TEST_CASE("distributed: train.<stage>.shards is parsed, written only when set, checked against the batch", "[dist]") {
  RunConfig c = train_test::tiny_model_config();
  REQUIRE(run_config_to_json_text(c).find("shards") == std::string::npos);  // older run folders keep their text
  c.vae.shards = 2;
  REQUIRE(run_config_from_json_text(run_config_to_json_text(c), "cfg.json").vae.shards == 2);
  c.vae.shards = c.vae.batch_size + 1;
  REQUIRE_THROWS_WITH(run_config_from_json_text(run_config_to_json_text(c), "cfg.json"), Catch::Contains("vae.shards"));
}

#ifdef GENUDC_MPIEXEC  // genudc built with MPI (tests/CMakeLists.txt)
namespace {

struct Scratch {
  fs::path path;
  explicit Scratch(const std::string& name)
      : path(fs::temp_directory_path() / ("genudc_test_dist_" + name + "_" + std::to_string(::getpid()))) {
    fs::remove_all(path);
    fs::create_directories(path);
  }
  ~Scratch() {
    std::error_code ec;
    fs::remove_all(path, ec);
  }
  std::string operator/(const std::string& s) const { return (path / s).string(); }
};

// Exit status of `cmd` run by sh with one OpenMP thread per process (-1 when it did not exit).
int shell(const std::string& cmd) {
  const int st = std::system(("OMP_NUM_THREADS=1 OMP_WAIT_POLICY=passive " + cmd).c_str());
  return WIFEXITED(st) ? WEXITSTATUS(st) : -1;
}
std::string genudc_cmd(int ranks, const std::string& args) {
  const std::string bin = GENUDC_BINARY;
  if (ranks == 1) return bin + " " + args;
  return std::string(GENUDC_MPIEXEC) + " --allow-run-as-root --oversubscribe -np " + std::to_string(ranks) +
         " -x OMP_NUM_THREADS -x OMP_WAIT_POLICY " + bin + " " + args;
}
int run_genudc(int ranks, const std::string& args) { return shell(genudc_cmd(ranks, args) + " > /dev/null"); }

// Six boxes at X = 8 as .udc files, and the tiny config with `shards` shards per batch of four.
void write_tiny_run(const Scratch& s, int shards = 2) {
  fs::create_directories(s / "data");
  for (const UdcGrid& g : random_box_grids(8, 6, 7)) save_udc(s / ("data/" + g.name + ".udc"), g);
  RunConfig c = train_test::tiny_model_config();
  c.data.holdout_fraction = 0.2;
  c.ddpm.latent_copies = 2;
  for (StageConfig* st : {&c.vae, &c.diffusion, &c.refiner}) {
    st->steps = 4;
    st->batch_size = 4;
    st->shards = shards;
    st->lr = 2e-3f;
    st->warmup_steps = 2;
    st->checkpoint_every = 2;
  }
  write_file_atomic(s / "config.json", run_config_to_json_text(c));
}

std::string train_args(const Scratch& s, const std::string& stage, const std::string& run, int steps) {
  return "train " + stage + " --data " + (s / "data") + " --config " + (s / "config.json") + " --out " + (s / run) +
         " --steps " + std::to_string(steps);
}

// An eval JSON without the fields that measure time or name the thread count, the generated set's
// files by name (the two runs evaluate two folders).
nlohmann::json eval_values(const std::string& path) {
  nlohmann::json j = nlohmann::json::parse(read_file_text(path));
  j.erase("seconds");
  j["protocol"].erase("threads");
  for (auto& f : j["gen_files"]) f = fs::path(f.get<std::string>()).filename().string();
  return j;
}

}  // namespace

TEST_CASE("distributed: 2 ranks train and sample as 1 rank, bit for bit, and resume on another rank count", "[dist][mpi]") {
  Scratch s("train");
  write_tiny_run(s);
  for (const char* stage : {"vae", "diffusion", "refiner"}) {
    REQUIRE(run_genudc(1, train_args(s, stage, "one", 4)) == 0);
    REQUIRE(run_genudc(2, train_args(s, stage, "two", 4)) == 0);
    INFO(stage);
    REQUIRE(read_file_bytes(checkpoint_path(s / "one", stage)) == read_file_bytes(checkpoint_path(s / "two", stage)));
    REQUIRE(read_file_text(loss_csv_path(s / "one", stage)) == read_file_text(loss_csv_path(s / "two", stage)));
  }
  REQUIRE(read_file_bytes(latent_cache_path(s / "one")) == read_file_bytes(latent_cache_path(s / "two")));
  // Sampling: the ranks share the batches; every file as one process writes it.
  for (int ranks : {1, 2})
    REQUIRE(run_genudc(ranks, "sample --run " + (s / "one") + " --n 3 --batch 1 --steps 4 -o " + (s / ("samples" + std::to_string(ranks)))) == 0);
  size_t files = 0;
  for (const auto& e : fs::directory_iterator(s / "samples1")) {
    REQUIRE(read_file_bytes(e.path().string()) == read_file_bytes(s / ("samples2/" + e.path().filename().string())));
    ++files;
  }
  REQUIRE(files >= 3);
  // Two steps on two ranks, resumed to four on one rank: the uninterrupted run's checkpoint.
  REQUIRE(run_genudc(2, train_args(s, "vae", "mixed", 2)) == 0);
  REQUIRE(run_genudc(1, train_args(s, "vae", "mixed", 4) + " --resume") == 0);
  REQUIRE(read_file_bytes(checkpoint_path(s / "mixed", "vae")) == read_file_bytes(checkpoint_path(s / "one", "vae")));
}

TEST_CASE("distributed: gradient buckets summed during the backward pass change no bit", "[dist][mpi]") {
  // Four shards: each of the 2 ranks runs two, and posts its buckets during the second backward pass.
  // 0.01 MiB buckets: dozens per update, the all-gather of one beside the all-to-all of the next.
  Scratch s("overlap");
  write_tiny_run(s, 4);
  REQUIRE(run_genudc(2, train_args(s, "vae", "buckets", 3) + " --bucket-mb 0.01") == 0);
  REQUIRE(run_genudc(2, train_args(s, "vae", "whole", 3) + " --no-overlap") == 0);
  REQUIRE(run_genudc(1, train_args(s, "vae", "one", 3)) == 0);
  const std::vector<uint8_t> one = read_file_bytes(checkpoint_path(s / "one", "vae"));
  REQUIRE(read_file_bytes(checkpoint_path(s / "buckets", "vae")) == one);
  REQUIRE(read_file_bytes(checkpoint_path(s / "whole", "vae")) == one);
}

TEST_CASE("distributed: 2 ranks fit and evaluate as 1 rank", "[dist][mpi]") {
  Scratch s("fit_eval");
  const std::vector<std::string> meshes = udc_test::bundled_meshes();
  REQUIRE(meshes.size() >= 6);
  std::string inputs;
  fs::create_directories(s / "ref");
  for (size_t i = 0; i < 3; ++i) inputs += " " + meshes[i];
  for (size_t i = 3; i < 6; ++i) fs::copy_file(meshes[i], s / ("ref/" + fs::path(meshes[i]).filename().string()));
  for (int ranks : {1, 2}) {
    const std::string out = s / ("fit" + std::to_string(ranks));
    REQUIRE(run_genudc(ranks, "fit" + inputs + " -r 16 -q -o " + out + " --json " + out + ".json") == 0);
    REQUIRE(run_genudc(ranks, "eval --gen " + out + " --ref " + (s / "ref") + " --metrics cd,emd,lfd --points 256 --lfd-px 64 --json " +
                              (s / ("eval" + std::to_string(ranks) + ".json"))) == 0);
  }
  size_t files = 0;
  for (const auto& e : fs::directory_iterator(s / "fit1")) {
    REQUIRE(read_file_bytes(e.path().string()) == read_file_bytes(s / ("fit2/" + e.path().filename().string())));
    ++files;
  }
  REQUIRE(files == 3);
  auto fit_json = [&](const std::string& p) {
    nlohmann::json j = nlohmann::json::parse(read_file_text(p));
    for (auto& m : j["meshes"]) {
      m.erase("load_ms");
      m.erase("fit_ms");
      m["output"] = fs::path(m["output"].get<std::string>()).filename().string();
    }
    return j;
  };
  REQUIRE(fit_json(s / "fit1.json") == fit_json(s / "fit2.json"));
  REQUIRE(eval_values(s / "eval1.json") == eval_values(s / "eval2.json"));
}

TEST_CASE("distributed: a killed rank ends the job, a bad file stops all ranks with one message", "[dist][mpi]") {
  Scratch s("fail");
  write_tiny_run(s);
  // Rank 1 (found by its environment) is killed with SIGKILL a second after the job is training (rank 0
  // wrote config.json, so both ranks passed the setup); `timeout` bounds the test: mpirun must end on its
  // own with an error well before.
  const std::string script =
      genudc_cmd(2, train_args(s, "vae", "killed", 1000000) + " > /dev/null 2>&1") + " & job=$!; " +
      "for i in $(seq 100); do [ -f " + (s / "killed/config.json") + " ] && break; sleep 0.3; done; sleep 1; " +
      "for p in $(pgrep -P $job); do tr \"\\0\" \"\\n\" < /proc/$p/environ | grep -qx OMPI_COMM_WORLD_RANK=1 && kill -9 $p; done; "
      "wait $job";
  const int code = shell("timeout 60 sh -c '" + script + "'");
  REQUIRE(code != 0);
  REQUIRE(code != 124);  // not the timeout
  // A truncated .udc file: every rank reads it; one message names it, exit code 1.
  write_file_atomic(s / "data/zz_bad.udc", "UDC1");
  REQUIRE(shell(genudc_cmd(2, train_args(s, "vae", "bad", 2)) + " > /dev/null 2> " + (s / "err.txt")) == 1);
  const std::string err = read_file_text(s / "err.txt");
  INFO(err);
  REQUIRE(err.find("zz_bad.udc") != std::string::npos);
  REQUIRE(err.find("zz_bad.udc") == err.rfind("zz_bad.udc"));
}
#endif
