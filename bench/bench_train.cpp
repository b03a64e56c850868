// `genudc bench train --config paper-64|tiny-32|FILE [--repeats R] [--torch auto|on|off] [--json FILE] [--load K]
//  [--precision fp32|bf16]`:
// seconds per training step and peak resident memory of each stage (vae, diffusion, refiner) at batch 1
// and at the preset's batch, each measured in a fresh child process (so peaks do not mix), next to the
// same architecture in PyTorch (bench/torch_compare_train.py, same process layout, 2 threads).
// --load K measures each genudc step a second time beside K competing busy loops (bench/busy_load.h)
// and prints the loaded time and its speed as a share of the quiet one.
// --profile FILE.json (or GENUDC_PROFILE=FILE.json) profiles the timed steps of each quiet genudc
// measurement (tensor/profiler.h): table on stderr and in FILE-STAGE-bB.txt, trace in FILE-STAGE-bB.json.
//
// --precision bf16 times each step in fp32 and in bf16 (tensor/precision.h), fresh children in turn,
// and prints the bf16 speed-up instead of the PyTorch columns, in wall time and in CPU time.
//
// Internal mode (one measurement, one JSON line on stdout): --measure STAGE --batch B [--shards K]
// [--no-overlap] [--bucket-mb MB], also under mpirun (bench/distributed.sh: 1 vs 2 ranks).
#include <time.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <memory>
#include <nlohmann/json.hpp>

#include "bench/busy_load.h"
#include "tensor/cpu.h"
#include "tensor/distributed.h"
#include "tensor/fileio.h"
#include "tensor/json_text.h"
#include "tensor/kernels/bf16.h"
#include "tensor/kernels/fma_peak.h"
#include "tensor/kernels/thread_scratch.h"
#include "tensor/profiler.h"
#include "cli/command.h"
#include "train/toy_grids.h"
#include "train/step_runner.h"

namespace {

namespace fs = std::filesystem;
using json = nlohmann::json;

struct BenchTrainOptions {
  std::string config = "tiny-32";
  int repeats = 3;
  std::string torch = "auto";
  std::string json_out;
  int load = 0;         // competing busy loops for a second, loaded measurement
  std::string profile;  // FILE.json: profile each quiet measurement into FILE-STAGE-bB.json
  std::string measure;  // internal
  int batch = 0;        // internal
  int shards = 1;       // internal: train.<stage>.shards (mpirun -np N needs N <= shards)
  bool sizes = false;   // internal: only the parameter count and the bytes summed over ranks per step
  genudc::ReduceOptions reduce;  // internal: --no-overlap, --bucket-mb
  std::optional<genudc::Precision> precision;  // bf16: fp32 and bf16 side by side; with --measure: of the steps
};

std::string self_exe() { return fs::read_symlink("/proc/self/exe").string(); }

// A preset name is looked up as configs/<name>.json beside the working directory, then beside the binary.
std::string resolve_config(const std::string& c) {
  if (fs::exists(c)) return c;
  for (const fs::path& base : {fs::current_path(), fs::path(self_exe()).parent_path().parent_path()})
    if (fs::exists(base / "configs" / (c + ".json"))) return (base / "configs" / (c + ".json")).string();
  throw genudc::FileError(c, "no such config file or preset (configs/<name>.json)");
}

double peak_rss_mb() {  // VmHWM of this process
  std::ifstream in("/proc/self/status");
  std::string line;
  while (std::getline(in, line))
    if (line.rfind("VmHWM:", 0) == 0) return std::stod(line.substr(6)) / 1024.0;
  return 0;
}

// CPU time of all this process's threads (user + system): on a shared, loaded machine it counts the
// work of a step, not the time slices the step waited for.
double process_cpu_seconds() {
  timespec t;
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &t);
  return double(t.tv_sec) + 1e-9 * double(t.tv_nsec);
}

void measure(const BenchTrainOptions& o) {
  const genudc::PrecisionScope precision(o.precision.value_or(genudc::Precision::fp32));
  genudc::RunConfig cfg = genudc::load_run_config(resolve_config(o.config));
  genudc::StageConfig& sc = cfg.stage(o.measure);
  sc.batch_size = o.batch;
  sc.shards = o.shards;
  sc.warmup_steps = 0;
  // The VAE's and refiner's grids; the diffusion stage trains on random latents and never reads them
  // (8 grids at 64^3 are 30 MiB of its peak RSS; PyTorch's side holds no data set either).
  const auto data = o.measure == "diffusion" ? std::vector<genudc::UdcGrid>()
                                             : genudc::random_box_grids(cfg.model.resolution, std::max(8, o.batch), 1);
  genudc::StepRunner runner(o.measure, cfg, data, o.reduce);
  if (o.sizes) {
    std::printf("%s\n", genudc::json_text(json{{"stage", o.measure}, {"params", runner.parameter_count()},
                                                {"reduced_bytes_per_step", runner.reduced_bytes()},
                                                {"buckets", runner.buckets()}}).c_str());
    return;
  }
  runner.step();  // warm-up: allocator cache, first-touch
  if (genudc::profiler::on()) genudc::profiler::start();  // GENUDC_PROFILE: the timed steps only
  std::vector<double> times, cpu_times;
  float loss = 0;
  for (int r = 0; r < o.repeats; ++r) {
    const auto t0 = std::chrono::steady_clock::now();
    const double c0 = process_cpu_seconds();
    loss = runner.step();
    cpu_times.push_back(process_cpu_seconds() - c0);
    times.push_back(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
  }
  genudc::profiler::stop();  // cli/main.cpp writes the outputs
  // The machine's state, right after the timed steps (tensor/kernels/fma_peak.h: this VM's far state
  // makes 2-thread steps up to 1.5x slower).
  const double round_trip = genudc::measure_core_round_trip_ns();
  std::sort(times.begin(), times.end());
  std::sort(cpu_times.begin(), cpu_times.end());
  json j = {{"stage", o.measure},        {"batch", o.batch},
            {"sec_per_step", times[times.size() / 2]}, {"cpu_sec_per_step", cpu_times[cpu_times.size() / 2]},
            {"peak_rss_mb", peak_rss_mb()},
            {"peak_live_tensor_mb", double(genudc::allocator_stats().peak_live_bytes) / (1 << 20)},
            {"thread_scratch_mb", double(genudc::conv3d_detail::thread_scratch_bytes()) / (1 << 20)},
            {"params", runner.parameter_count()},       {"loss", loss},
            {"threads", genudc::num_threads()},         {"ranks", genudc::dist::size()},
            {"shards", o.shards},                       {"reduced_bytes_per_step", runner.reduced_bytes()},
            {"overlap", o.reduce.overlap},              {"bucket_mb", o.reduce.bucket_mb},
            {"buckets", runner.buckets()},              {"precision", genudc::precision_name(genudc::compute_precision())},
            {"core_round_trip_ns", genudc::json_number_or_null(round_trip)}};
  if (genudc::dist::is_root()) std::printf("%s\n", genudc::json_text(j).c_str());
}

// Runs `cmd` and parses the last line of its stdout as JSON (null JSON on failure).
json run_json(const std::string& cmd) {
  FILE* p = popen(cmd.c_str(), "r");
  if (!p) return nullptr;
  std::string out, last;
  char buf[4096];
  while (fgets(buf, sizeof buf, p)) out += buf;
  const int rc = pclose(p);
  size_t end = out.find_last_not_of("\n");
  if (rc != 0 || end == std::string::npos) return nullptr;
  size_t start = out.rfind('\n', end);
  last = out.substr(start == std::string::npos ? 0 : start + 1, end + 1 - (start == std::string::npos ? 0 : start + 1));
  try {
    return json::parse(last);
  } catch (...) {
    return nullptr;
  }
}

std::string quote(const std::string& s) { return "'" + s + "'"; }

// FILE.json -> FILE-STAGE-bBATCH.json
std::string child_trace_path(const std::string& profile, const std::string& stage, const std::string& batch) {
  return profile.substr(0, profile.size() - std::string(".json").size()) + "-" + stage + "-b" + batch + ".json";
}

// --precision bf16: the steps of every stage in fp32 and in bf16, one fresh child each, in turn.
void run_bench_bf16(const BenchTrainOptions& o, const std::string& cfg_path, const genudc::RunConfig& cfg) {
  if (!genudc::has_avx512_bf16())
    throw std::invalid_argument("--precision bf16: this CPU has no AVX512-BF16 (or GENUDC_ISA=avx2 is set)");
  const int threads = genudc::num_threads();
  std::printf("genudc bench train --precision bf16: config %s (X = %d), %d threads, median of %d steps after 1 warm-up "
              "step, fp32 and bf16 children in turn\n",
              cfg_path.c_str(), cfg.model.resolution, threads, o.repeats);
  std::printf("%-10s %5s %12s %12s %8s %11s %11s %8s %11s %11s\n", "stage", "batch", "fp32 s", "bf16 s", "speed",
              "fp32 cpu s", "bf16 cpu s", "cpu", "fp32 MiB", "bf16 MiB");
  json rows = json::array();
  for (const std::string& stage : std::vector<std::string>{"vae", "diffusion", "refiner"}) {
    if (stage == "refiner" && cfg.model.joint_fv) continue;
    const int b = cfg.stage(stage).batch_size;
    const std::string cmd = quote(self_exe()) + " bench train --threads " + std::to_string(threads) + " --config " +
                            quote(cfg_path) + " --measure " + stage + " --batch " + std::to_string(b) +
                            " --repeats " + std::to_string(o.repeats) + " --precision ";
    const json f = run_json("GENUDC_PROFILE= " + cmd + "fp32"), h = run_json("GENUDC_PROFILE= " + cmd + "bf16");
    if (f.is_null() || h.is_null()) throw std::runtime_error("measurement of " + stage + " failed");
    const double sf = f["sec_per_step"], sh = h["sec_per_step"], cf = f["cpu_sec_per_step"], ch = h["cpu_sec_per_step"];
    std::printf("%-10s %5d %12.4f %12.4f %7.2fx %11.4f %11.4f %7.2fx %11.0f %11.0f\n", stage.c_str(), b, sf, sh,
                sf / sh, cf, ch, cf / ch, double(f["peak_rss_mb"]), double(h["peak_rss_mb"]));
    std::fflush(stdout);
    rows.push_back({{"stage", stage}, {"batch", b}, {"fp32", f}, {"bf16", h}, {"speed", sf / sh}});
  }
  std::printf("speed = fp32 s / bf16 s (target >= 1.5); cpu = the same for the steps' CPU time, all threads (on a "
              "loaded machine the steady figure)\n");
  if (!o.json_out.empty())
    genudc::write_file_atomic(o.json_out, genudc::json_text(json{{"config", cfg_path}, {"threads", threads},
                                                                  {"precision", "bf16"}, {"rows", rows}}, 2) + "\n");
}

void run_bench(const BenchTrainOptions& o) {
  const std::string cfg_path = resolve_config(o.config);
  const genudc::RunConfig cfg = genudc::load_run_config(cfg_path);
  if (o.precision == genudc::Precision::bf16) return run_bench_bf16(o, cfg_path, cfg);
  const fs::path script = fs::path(self_exe()).parent_path().parent_path() / "bench" / "torch_compare_train.py";
  const fs::path script_cwd = fs::current_path() / "bench" / "torch_compare_train.py";
  const std::string torch_script = fs::exists(script_cwd) ? script_cwd.string() : script.string();
  bool use_torch = o.torch != "off" && fs::exists(torch_script);
  if (o.torch == "on" && !use_torch) throw genudc::FileError(torch_script, "not found (--torch on)");
  const int threads = genudc::num_threads();
  // Profiling happens in the measuring children, one trace each: this process hands it over.
  const std::string profile = o.profile.empty() ? genudc::profiler::env_session_path() : o.profile;
  genudc::profiler::cancel_env_session();
  if (!profile.empty()) genudc::profiler::check_output_path("--profile", profile);
  std::printf("genudc bench train: config %s (X = %d), %d threads, median of %d steps after 1 warm-up step\n",
              cfg_path.c_str(), cfg.model.resolution, threads, o.repeats);
  std::printf("%-10s %5s %12s %12s %7s %11s %11s %7s", "stage", "batch", "genudc s", "torch s", "ratio",
              "genudc MiB", "torch MiB", "ratio");
  if (o.load > 0) std::printf(" %12s %7s", ("s, load " + std::to_string(o.load)).c_str(), "speed");
  std::printf(" %8s\n", "trip ns");
  json rows = json::array();
  std::string torch_setup;  // the PyTorch configuration, as torch_compare_train.py reports it
  std::vector<std::string> stages{"vae", "diffusion"};
  if (!cfg.model.joint_fv) stages.push_back("refiner");
  for (const std::string& stage : stages) {
    std::vector<int> batches{1};
    if (cfg.stage(stage).batch_size != 1) batches.push_back(cfg.stage(stage).batch_size);
    for (int b : batches) {
      const std::string args = " --config " + quote(cfg_path) + " --measure " + stage + " --batch " + std::to_string(b) +
                               " --repeats " + std::to_string(o.repeats);
      const std::string ours_cmd = quote(self_exe()) + " bench train --threads " + std::to_string(threads) + args;
      const std::string trace = profile.empty() ? "" : child_trace_path(profile, stage, std::to_string(b));
      json ours = run_json("GENUDC_PROFILE=" + quote(trace) + " " + ours_cmd);
      json loaded = nullptr;
      if (o.load > 0) {
        const genudc::bench::BusyLoad load(o.load);
        loaded = run_json("GENUDC_PROFILE= " + ours_cmd);
      }
      json theirs = nullptr;
      if (use_torch) {
        // PyTorch runs with the user's OpenMP settings, not the spin count genudc chose for itself.
        const std::string own = genudc::wait_policy_is_genudc_default() ? "env -u GOMP_SPINCOUNT " : "";
        theirs = run_json(own + "OMP_NUM_THREADS=" + std::to_string(threads) +
                          " LD_LIBRARY_PATH=/usr/lib/x86_64-linux-gnu/openblas-openmp /usr/bin/python3 " +
                          quote(torch_script) + args + " --threads " + std::to_string(threads) + " 2>/dev/null");
        if (theirs.is_null() && o.torch == "on") throw std::runtime_error("torch_compare_train.py failed");
        if (!theirs.is_null() && theirs.contains("setup")) torch_setup = theirs["setup"];
      }
      if (ours.is_null() || (o.load > 0 && loaded.is_null())) throw std::runtime_error("measurement of " + stage + " at batch " + std::to_string(b) + " failed");
      const double s = ours["sec_per_step"], m = ours["peak_rss_mb"];
      char ts[32] = "-", tm[32] = "-", rs[32] = "-", rm[32] = "-";
      if (!theirs.is_null()) {
        const double s2 = theirs["sec_per_step"], m2 = theirs["peak_rss_mb"];
        std::snprintf(ts, sizeof ts, "%.4f", s2);
        std::snprintf(tm, sizeof tm, "%.0f", m2);
        std::snprintf(rs, sizeof rs, "%.2f", s / s2);
        std::snprintf(rm, sizeof rm, "%.2f", m / m2);
      }
      std::printf("%-10s %5d %12.4f %12s %7s %11.0f %11s %7s", stage.c_str(), b, s, ts, rs, m, tm, rm);
      if (o.load > 0) {
        const double sl = loaded["sec_per_step"];
        std::printf(" %12.4f %6.0f%%", sl, 100 * s / sl);
      }
      const json& trip = ours["core_round_trip_ns"];
      std::printf(" %8s\n", trip.is_number() ? std::to_string(int(trip.get<double>())).c_str() : "-");
      std::fflush(stdout);
      rows.push_back({{"stage", stage}, {"batch", b}, {"genudc", ours}, {"torch", theirs}});
      if (o.load > 0) rows.back()["genudc_loaded"] = loaded;
    }
  }
  std::printf("ratio = genudc / torch (targets: time < 1, memory <= 0.70); trip ns = the core round trip after "
              "genudc's steps (~60 or ~300 ns: this VM's two states, docs/kernels.md session 14)\n");
  if (!torch_setup.empty()) std::printf("torch: %s\n", torch_setup.c_str());
  if (!profile.empty())
    std::printf("profiled: the genudc times include the profiler's overhead; traces %s, tables beside them (.txt)\n",
                child_trace_path(profile, "STAGE", "B").c_str());
  if (o.load > 0)
    std::printf("speed = quiet s / loaded s, the loaded run beside %d busy loop(s) started by the bench\n", o.load);
  if (!o.json_out.empty())
    genudc::write_file_atomic(o.json_out, genudc::json_text(json{{"config", cfg_path}, {"threads", threads},
                                                                  {"load", o.load}, {"rows", rows}},
                                                             2) + "\n");
}

genudc::CommandRegistrar reg("bench", "train", "Seconds per step and peak memory of each training stage vs PyTorch",
                             [](CLI::App& cmd) {
                               auto o = std::make_shared<BenchTrainOptions>();
                               cmd.add_option("--config", o->config, "paper-64 | tiny-32 | ... or a config file");
                               cmd.add_option("--repeats", o->repeats, "Timed steps (median)")->check(CLI::PositiveNumber);
                               cmd.add_option("--torch", o->torch, "PyTorch comparison: auto | on | off")
                                   ->check(CLI::IsMember({"auto", "on", "off"}));
                               cmd.add_option("--json", o->json_out, "Write the table as JSON");
                               cmd.add_option("--load", o->load,
                                              "Also time each genudc step beside K competing busy loops")
                                   ->check(CLI::Range(0, 64));
                               cmd.add_option("--profile", o->profile,
                                              "Profile the timed genudc steps: FILE-STAGE-bB.json (Chrome trace) "
                                              "and .txt (per-op table, also on stderr)");
                               cmd.add_option("--measure", o->measure, "(internal) measure one stage")
                                   ->check(CLI::IsMember({"vae", "diffusion", "refiner"}));
                               cmd.add_option("--batch", o->batch, "(internal) batch of --measure");
                               cmd.add_option("--shards", o->shards, "(internal) gradient shards of --measure (bench/distributed.sh)")
                                   ->check(CLI::PositiveNumber);
                               cmd.add_flag("--sizes", o->sizes, "(internal) with --measure: sizes only, no steps");
                               genudc::add_threads_option(cmd);
                               genudc::add_reduce_options(cmd, o->reduce);
                               genudc::add_precision_option(cmd, o->precision, "fp32");
                               cmd.callback([o] {
                                 if (!o->measure.empty())
                                   measure(*o);
                                 else
                                   run_bench(*o);
                               });
                             });

}  // namespace
