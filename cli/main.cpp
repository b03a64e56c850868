// genudc: the command-line entry point. Commands register themselves (command.h).
#include <cstdio>
#include <map>

#include <chrono>
#include <sstream>
#include <thread>

#include "command.h"
#include "tensor/cpu.h"
#include "tensor/distributed.h"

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

}  // namespace genudc

// The command line as "genudc train vae" for error messages.
std::string command_name(const CLI::App& app) {
  std::string cmd = "genudc";
  for (const CLI::App* sub = &app; sub && !sub->get_subcommands().empty();) {
    sub = sub->get_subcommands().front();
    cmd += " " + sub->get_name();
  }
  return cmd;
}

int main(int argc, char** argv) {
  using namespace genudc;
  // Under mpirun (docs/distributed.md): rank 0 alone prints; the other ranks' stdout goes nowhere.
  dist::Session mpi(argc, argv);
  if (!dist::is_root() && !std::freopen("/dev/null", "w", stdout)) return 1;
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
  } catch (const CLI::ParseError& e) {
    if (dist::is_root()) return app.exit(e);
    std::ostringstream sink;  // every rank parses the same line: rank 0 speaks for them
    return app.exit(e, sink, sink);
  } catch (const ExitCode& e) {
    return e.code;
  } catch (const dist::AgreedError& e) {  // the same error on every rank
    if (dist::is_root()) std::fprintf(stderr, "%s: error: %s\n", command_name(app).c_str(), e.what());
    return 1;
  } catch (const std::exception& e) {
    if (dist::size() == 1) {
      std::fprintf(stderr, "%s: error: %s\n", command_name(app).c_str(), e.what());
      return 1;
    }
    // One rank failed on its own (or all did outside dist::agree): rank 0 reports at once, another rank
    // after a second, so that an error every rank hits is printed once before MPI_Abort ends the job.
    if (!dist::is_root()) std::this_thread::sleep_for(std::chrono::seconds(1));
    dist::abort(command_name(app), e.what(), 1);
  }
  return 0;
}
