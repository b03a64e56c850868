// genudc: the command-line entry point. Commands register themselves (command.h).
#include <cerrno>
#include <csignal>
#include <cstdio>
#include <cstring>
#include <map>
#include <new>

#include <chrono>
#include <sstream>
#include <thread>

#include "command.h"
#include "tensor/cpu.h"
#include "tensor/fileio.h"
#include "tensor/distributed.h"
#include "tensor/profiler.h"

namespace genudc {

std::vector<CommandSpec>& command_registry() {
  static std::vector<CommandSpec> registry;
  return registry;
}

void add_threads_option(CLI::App& cmd) {
  cmd.add_option_function<long long>(
         "--threads",
         [](long long n) {
           const std::string problem = thread_count_problem(n);
           if (!problem.empty()) throw CLI::ValidationError("--threads", problem);
           set_num_threads(int(n));
         },
         "OpenMP threads, 1.." + std::to_string(kMaxThreads) + " (default: OMP_NUM_THREADS or all cores)");
}

void add_shell_options(CLI::App& cmd, double& thin, double& thick) {
  cmd.add_option("--thin-shell", thin,
                 "Parallel sheets closer than CELLS grid cells are moved onto their mid-surface before the "
                 "crossings are computed (0 = off: the exact crossings; docs/udc.md)")
      ->check(CLI::Range(0.0, 2.0));
  cmd.add_option("--thick-shell", thick,
                 "Sheets closer than CELLS but not closer than --thin-shell are pushed apart to CELLS (0 = off)")
      ->check(CLI::Range(0.0, 2.0));
}

void add_qef_cutoff_option(CLI::App& cmd, double& cutoff) {
  cmd.add_option("--qef-cutoff", cutoff,
                 "QEF eigen-directions below FRACTION of the largest are dropped: lower keeps shallower creases "
                 "(0.05 drops those under 25 degrees, 0.01 under 11; changes V only; docs/udc.md)")
      ->check(CLI::Range(1e-4, 0.5));
}

void add_optimize_v_option(CLI::App& cmd, int& rounds) {
  cmd.add_option("--optimize-v", rounds,
                 "After the QEF, ROUNDS rounds of moving the vertices against the input mesh to raise normal "
                 "consistency (F unchanged; ~0.5 s per mesh at 64^3 with 10, the tested setting; 0 = off; docs/udc.md)")
      ->check(CLI::Range(0, 1000));
}

void add_precision_option(CLI::App& cmd, std::optional<Precision>& p, const std::string& what) {
  cmd.add_option_function<std::string>(
         "--precision", [&p](const std::string& name) { p = parse_precision(name); },
         "fp32 | bf16: operands of conv3d, matmul and attention in bf16, fp32 accumulation, master weights and "
         "optimiser (fp32 with one info line where the CPU lacks AVX512-BF16; default: " + what + ")")
      ->check(CLI::IsMember({"fp32", "bf16"}));
}

// "genudc fit", "genudc bench ops": the command that ran, for error lines.
static std::string command_name(const CLI::App& app) {
  std::string cmd = "genudc";
  for (const CLI::App* sub = &app; sub && !sub->get_subcommands().empty();) {
    sub = sub->get_subcommands().front();
    cmd += " " + sub->get_name();
  }
  return cmd;
}

// What the command printed must have reached stdout: a full disk (/dev/full) or a closed pipe
// (SIGPIPE is ignored) is one error line and exit 1, not a silent exit 0 with the output lost.
static int finish_stdout(const CLI::App& app, int code) {
  errno = 0;
  if (std::fflush(stdout) == 0 && !std::ferror(stdout)) return code;
  const int err = errno;
  std::fprintf(stderr, "%s: error: cannot write to standard output: %s\n", command_name(app).c_str(),
               err ? std::strerror(err) : "write failed");
  return code == 0 ? 1 : code;
}

}  // namespace genudc

int main(int argc, char** argv) {
  using namespace genudc;
  reexec_with_default_wait_policy(argv);  // before any OpenMP region (see tensor/cpu.h)
  // A file-size limit (ulimit -f) or a closed pipe must not kill the process silently: with the
  // signals ignored, the write fails with EFBIG / EPIPE and the writer reports it naming the file
  // (write_file_atomic: nothing is left under the real name).
  std::signal(SIGXFSZ, SIG_IGN);
  std::signal(SIGPIPE, SIG_IGN);
  // Under mpirun (docs/distributed.md): rank 0 alone prints; the other ranks' stdout goes nowhere.
  dist::Session mpi(argc, argv);
  if (!dist::is_root() && !std::freopen("/dev/null", "w", stdout)) return 1;
  std::string command_line = "genudc";
  for (int i = 1; i < argc; ++i) command_line += std::string(" ") + argv[i];
  try {
    profiler::start_from_env(command_line);  // GENUDC_PROFILE=FILE.json (tensor/profiler.h)
  } catch (const std::exception& e) {
    std::fprintf(stderr, "genudc: error: %s\n", e.what());
    return 1;
  }
  CLI::App app{"genudc: Unsigned Dual Contouring meshes: fitting, extraction, generation (VAE + latent DDPM + "
               "vertex refiner) and evaluation, on a from-scratch CPU engine."};
  app.require_subcommand(1);
  std::map<std::string, CLI::App*> parents;
  for (const CommandSpec& spec : command_registry())
    if (!spec.parent.empty() && !parents.count(spec.parent)) {
      parents[spec.parent] = app.add_subcommand(spec.parent, spec.parent == "bench" ? "Benchmarks" : spec.parent);
      parents[spec.parent]->require_subcommand(1);
    }
  for (const CommandSpec& spec : command_registry()) {
    CLI::App* parent = spec.parent.empty() ? &app : parents[spec.parent];
    spec.setup(*parent->add_subcommand(spec.name, spec.description));
  }
  try {
    app.parse(argc, argv);
    profiler::finish_from_env();  // written only when the command succeeded
  } catch (const CLI::ParseError& e) {
    if (dist::is_root()) return finish_stdout(app, app.exit(e));
    std::ostringstream sink;  // every rank parses the same line: rank 0 speaks for them
    return app.exit(e, sink, sink);
  } catch (const ExitCode& e) {
    return finish_stdout(app, e.code);
  } catch (const dist::AgreedError& e) {  // the same error on every rank
    if (dist::is_root()) std::fprintf(stderr, "%s: error: %s\n", command_name(app).c_str(), printable(e.what()).c_str());
    return 1;
  } catch (const std::bad_alloc&) {
    // Readers check declared sizes before allocating; this is the last resort: name the whole command
    // line, so the files involved are named.
    std::fprintf(stderr, "%s: error: out of memory (std::bad_alloc) running: %s\n", command_name(app).c_str(),
                 printable(command_line).c_str());
    return 1;
  } catch (const std::exception& e) {
    if (dist::size() == 1) {
      std::fprintf(stderr, "%s: error: %s\n", command_name(app).c_str(), printable(e.what()).c_str());
      return 1;
    }
    // One rank failed on its own (or all did outside dist::agree): rank 0 reports at once, another rank
    // after a second, so that an error every rank hits is printed once before MPI_Abort ends the job.
    if (!dist::is_root()) std::this_thread::sleep_for(std::chrono::seconds(1));
    dist::abort(command_name(app), printable(e.what()), 1);
  }
  return finish_stdout(app, 0);
}
