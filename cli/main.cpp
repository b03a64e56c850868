// genudc: the command-line entry point. Commands register themselves (command.h).
#include <cstdio>
#include <map>

#include "command.h"
#include "tensor/cpu.h"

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

int main(int argc, char** argv) {
  using namespace genudc;
  reexec_with_default_wait_policy(argv);  // before any OpenMP region (see tensor/cpu.h)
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
    return app.exit(e);
  } catch (const ExitCode& e) {
    return e.code;
  } catch (const std::exception& e) {
    std::string cmd = "genudc";
    for (const CLI::App* sub = &app; sub && !sub->get_subcommands().empty();) {
      sub = sub->get_subcommands().front();
      cmd += " " + sub->get_name();
    }
    std::fprintf(stderr, "%s: error: %s\n", cmd.c_str(), e.what());
    return 1;
  }
  return 0;
}
