// The genudc command line: each command lives in its own file and registers itself here.
//
//   static genudc::CommandRegistrar reg("fit", "Fit meshes to UDC grids", [](CLI::App& cmd) {
//     auto opt = std::make_shared<FitOptions>();
//     cmd.add_option("inputs", opt->inputs, "Mesh files or folders")->required();
//     cmd.callback([opt] { run_fit(*opt); });   // throw std::exception on errors
//   });
//
// A parent of "bench" makes it `genudc bench <name>`. An exception escaping a callback is printed
// as one line "genudc <command>: error: <what>" and the exit code is 1. A callback that wants a
// different exit code (e.g. 2 when some inputs of a batch failed) throws ExitCode.
#pragma once
#include <CLI/CLI.hpp>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "tensor/precision.h"

namespace genudc {

struct CommandSpec {
  std::string parent;  // "" for top-level, "bench" for `genudc bench <name>`
  std::string name, description;
  std::function<void(CLI::App&)> setup;
};

std::vector<CommandSpec>& command_registry();

struct CommandRegistrar {
  CommandRegistrar(std::string name, std::string description, std::function<void(CLI::App&)> setup) {
    command_registry().push_back({"", std::move(name), std::move(description), std::move(setup)});
  }
  CommandRegistrar(std::string parent, std::string name, std::string description,
                   std::function<void(CLI::App&)> setup) {
    command_registry().push_back({std::move(parent), std::move(name), std::move(description), std::move(setup)});
  }
};

// Thrown by a command to exit with a specific code after it has printed its own messages.
struct ExitCode {
  int code;
};

// Adds --threads N to `cmd`, applied (set_num_threads) before the callback runs.
void add_threads_option(CLI::App& cmd);

// Adds --thin-shell CELLS and --thick-shell CELLS into `thin` and `thick` (udc/fit.h FitOptions::
// thin_shell_cells, thick_shell_cells; 0 = off).
void add_shell_options(CLI::App& cmd, double& thin, double& thick);

// Adds --qef-cutoff FRACTION into `cutoff` (udc/fit.h FitOptions::qef_cutoff).
void add_qef_cutoff_option(CLI::App& cmd, double& cutoff);

// Adds --optimize-v ROUNDS into `rounds` (udc/fit.h FitOptions::optimize_rounds; 0 = off).
void add_optimize_v_option(CLI::App& cmd, int& rounds);

// Adds --precision fp32|bf16 (tensor/precision.h) into `p`; `what` says what the default is.
void add_precision_option(CLI::App& cmd, std::optional<Precision>& p, const std::string& what);

// Adds --no-overlap and --bucket-mb MB (how gradients travel between MPI ranks, train/grad_buckets.h;
// no effect on the result) into `r` (cli/cmd_train.cpp).
struct ReduceOptions;
void add_reduce_options(CLI::App& cmd, ReduceOptions& r);

}  // namespace genudc
