// `genudc fit INPUT... -o OUTDIR [-r 64] [--threads N] [--json SUMMARY]`: meshes -> .udc files.
// Exit code 2 when some inputs failed (after writing all the good ones).
#include <cstdio>
#include <memory>

#include "command.h"
#include "tensor/fileio.h"
#include "udc/batch.h"

namespace genudc {
namespace {

struct FitOptions {
  std::vector<std::string> inputs;
  std::string out_dir, json;
  int resolution = 64;
  bool quiet = false;
};

void run_fit(const FitOptions& o) {
  const std::vector<std::string> files = collect_mesh_inputs(o.inputs);
  if (files.empty()) throw std::runtime_error("no mesh files (.obj .off .ply .stl) found in the inputs");
  const std::vector<FitRecord> records = fit_batch(files, o.out_dir, o.resolution, !o.quiet);
  int failed = 0;
  for (const FitRecord& r : records)
    if (!r.ok) {
      ++failed;
      std::fprintf(stderr, "genudc fit: failed: %s\n", printable(r.error).c_str());
    }
  if (!o.json.empty()) write_file_atomic(o.json, fit_summary_json(records, o.resolution));
  std::printf("fit %zu meshes at %d^3: %zu written to %s, %d failed\n", records.size(), o.resolution,
              records.size() - size_t(failed), o.out_dir.c_str(), failed);
  if (failed) throw ExitCode{2};
}

CommandRegistrar reg("fit", "Fit meshes (files or folders) to .udc grids", [](CLI::App& cmd) {
  auto o = std::make_shared<FitOptions>();
  cmd.add_option("inputs", o->inputs, "Mesh files (.obj .off .ply .stl) or folders (recursive)")->required();
  cmd.add_option("-o,--out", o->out_dir, "Output folder: one <name>.udc per mesh")->required();
  cmd.add_option("-r,--resolution", o->resolution, "Grid resolution X")->check(CLI::Range(2, 512));
  cmd.add_option("--json", o->json, "Write a summary record per input to this JSON file");
  cmd.add_flag("-q,--quiet", o->quiet, "No progress bar");
  add_threads_option(cmd);
  cmd.callback([o] { run_fit(*o); });
});

}  // namespace
}  // namespace genudc
