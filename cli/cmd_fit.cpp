// `genudc fit INPUT... -o OUTDIR [-r 64] [--threads N] [--json SUMMARY]`: meshes -> .udc files.
// Exit code 2 when some inputs failed (after writing all the good ones).
#include <cstdio>
#include <memory>

#include "command.h"
#include "tensor/distributed.h"
#include "tensor/fileio.h"
#include "udc/batch.h"

namespace genudc {
namespace {

struct FitCommandOptions {
  std::vector<std::string> inputs;
  std::string out_dir, json;
  int resolution = 64;
  bool quiet = false;
  double thin_shell = 0, thick_shell = 0, qef_cutoff = kFitQefCutoff;
  int optimize = 0;  // FitOptions::optimize_rounds
};

void run_fit(const FitCommandOptions& o) {
  const std::vector<std::string> files = collect_mesh_inputs(o.inputs);
  if (files.empty()) throw std::runtime_error("no mesh files (.obj .off .ply .stl) found in the inputs");
  // Under MPI each rank fits a contiguous share of the files into OUTDIR (a folder every rank can
  // write); the records are gathered in input order.
  const dist::Range mine = dist::my_share(int64_t(files.size()));
  std::vector<FitRecord> records;
  FitOptions fo;
  fo.thin_shell_cells = o.thin_shell;
  fo.thick_shell_cells = o.thick_shell;
  fo.qef_cutoff = o.qef_cutoff;
  fo.optimize_rounds = o.optimize;
  dist::agree([&] { records = fit_batch(files, o.out_dir, o.resolution, !o.quiet, mine.first, mine.last, fo); });
  if (dist::size() > 1) {
    const std::vector<FitRecord> own(records.begin() + mine.first, records.begin() + mine.last);
    records.clear();
    for (const std::string& part : dist::all_gather(fit_records_to_json(own)))
      for (FitRecord& r : fit_records_from_json(part)) records.push_back(std::move(r));
  }
  int failed = 0;
  for (const FitRecord& r : records)
    if (!r.ok) {
      ++failed;
      if (dist::is_root()) std::fprintf(stderr, "genudc fit: failed: %s\n", printable(r.error).c_str());
    }
  if (!o.json.empty() && dist::is_root()) write_file_atomic(o.json, fit_summary_json(records, o.resolution));
  std::printf("fit %zu meshes at %d^3: %zu written to %s, %d failed\n", records.size(), o.resolution,
              records.size() - size_t(failed), o.out_dir.c_str(), failed);
  if (failed) throw ExitCode{2};
}

CommandRegistrar reg("fit", "Fit meshes (files or folders) to .udc grids", [](CLI::App& cmd) {
  auto o = std::make_shared<FitCommandOptions>();
  cmd.add_option("inputs", o->inputs, "Mesh files (.obj .off .ply .stl) or folders (recursive)")->required();
  cmd.add_option("-o,--out", o->out_dir, "Output folder: one <name>.udc per mesh")->required();
  cmd.add_option("-r,--resolution", o->resolution, "Grid resolution X")->check(CLI::Range(2, 512));
  cmd.add_option("--json", o->json, "Write a summary record per input to this JSON file");
  cmd.add_flag("-q,--quiet", o->quiet, "No progress bar");
  add_shell_options(cmd, o->thin_shell, o->thick_shell);
  add_qef_cutoff_option(cmd, o->qef_cutoff);
  add_optimize_v_option(cmd, o->optimize);
  add_threads_option(cmd);
  cmd.callback([o] { run_fit(*o); });
});

}  // namespace
}  // namespace genudc
