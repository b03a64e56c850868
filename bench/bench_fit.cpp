// `genudc bench fit [MESH...] [--repeats N] [--json FILE]`: per mesh, the median of N repeats of
// loading, fitting at 64^3 / 128^3 / 256^3 and extracting at 64^3, on one thread (the fitter is
// single-threaded per mesh; batches run meshes in parallel). Buffers are reused between repeats, as
// in a batch, after one untimed warm-up run. Default meshes: every file in <repo>/../shared/data/meshes.
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <nlohmann/json.hpp>

#include "bench/timing.h"
#include "cli/command.h"
#include "tensor/fileio.h"
#include "tensor/json_text.h"
#include "udc/extract.h"
#include "udc/fit.h"
#include "udc/mesh_io.h"

namespace genudc {
namespace {

using bench::Timing;

struct BenchFitOptions {
  std::vector<std::string> meshes;
  std::string json;
  int repeats = 9;
};

// Median over repeats of the thread's CPU time (the machine is shared: wall time of a 5 ms job is
// mostly other processes' time slices) and of the wall time.
template <class Fn>
Timing median_ms(int repeats, Fn&& fn) {
  return bench::median_timing(repeats, bench::CpuClock::thread, fn);
}

double median_of(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v.empty() ? 0 : v[v.size() / 2];
}

void run_bench_fit(BenchFitOptions o) {
  if (o.meshes.empty()) {
    // <repo>/build/genudc -> <repo>/../shared/data/meshes
    const std::filesystem::path exe = std::filesystem::read_symlink("/proc/self/exe");
    const std::string dir = (exe.parent_path().parent_path().parent_path() / "shared/data/meshes").string();
    if (!std::filesystem::is_directory(dir)) throw FileError(dir, "no such folder; pass mesh files");
    for (const auto& e : std::filesystem::directory_iterator(dir))
      if (is_mesh_file(e.path().string())) o.meshes.push_back(e.path().string());
    std::sort(o.meshes.begin(), o.meshes.end());
  }
  const int resolutions[3] = {64, 128, 256};
  std::printf("CPU ms of the thread, median of %d repeats (wall-clock median in the JSON)\n", o.repeats);
  std::printf("%-34s %7s %8s %8s %8s %8s %8s %9s\n", "mesh", "faces", "load", "fit64", "fit128", "fit256", "extr64",
              "flags64");
  nlohmann::json rows = nlohmann::json::array();
  std::vector<double> col[6];
  UdcGrid grid;
  for (const std::string& path : o.meshes) {
    TriMesh mesh;
    const Timing load = median_ms(o.repeats, [&] { mesh = read_mesh(path); });
    Timing fit[3];
    int64_t flags64 = 0;
    for (int r = 0; r < 3; ++r) {
      const int X = resolutions[r];
      const UdcTransform t = normalization_for(mesh, X);
      const int reps = X >= 256 ? std::max(1, o.repeats / 3) : o.repeats;
      fit[r] = median_ms(reps, [&] { fit_udc_into(mesh, X, t, grid); });
      if (X == 64) flags64 = grid.flagged_edges();
    }
    fit_udc_into(mesh, 64, normalization_for(mesh, 64), grid);
    TriMesh out;
    const Timing extract = median_ms(o.repeats, [&] { out = extract_mesh(grid); });
    const std::string name = std::filesystem::path(path).filename().string();
    std::printf("%-34s %7zu %8.2f %8.2f %8.2f %8.2f %8.2f %9lld\n", name.c_str(), mesh.faces.size(), load.cpu_ms,
                fit[0].cpu_ms, fit[1].cpu_ms, fit[2].cpu_ms, extract.cpu_ms, (long long)flags64);
    const double vals[6] = {double(mesh.faces.size()), load.cpu_ms, fit[0].cpu_ms, fit[1].cpu_ms, fit[2].cpu_ms,
                            extract.cpu_ms};
    for (int c = 0; c < 6; ++c) col[c].push_back(vals[c]);
    auto both = [](const Timing& t) { return nlohmann::json{{"cpu_ms", t.cpu_ms}, {"wall_ms", t.wall_ms}}; };
    rows.push_back({{"file", path},
                    {"faces", mesh.faces.size()},
                    {"load", both(load)},
                    {"fit64", both(fit[0])},
                    {"fit128", both(fit[1])},
                    {"fit256", both(fit[2])},
                    {"extract64", both(extract)},
                    {"flagged_edges64", flags64}});
  }
  std::printf("%-34s %7.0f %8.2f %8.2f %8.2f %8.2f %8.2f\n", "MEDIAN", median_of(col[0]), median_of(col[1]),
              median_of(col[2]), median_of(col[3]), median_of(col[4]), median_of(col[5]));
  if (!o.json.empty()) {
    nlohmann::json j = {{"repeats", o.repeats},
                        {"threads", 1},
                        {"meshes", rows},
                        {"median_cpu_ms", {{"load", median_of(col[1])},
                                           {"fit64", median_of(col[2])},
                                           {"fit128", median_of(col[3])},
                                           {"fit256", median_of(col[4])},
                                           {"extract64", median_of(col[5])}}}};
    write_file_atomic(o.json, json_text(j, 2) + "\n");
  }
}

CommandRegistrar reg("bench", "fit", "Fitting / extraction / loading times per mesh (median, one thread)",
                     [](CLI::App& cmd) {
                       auto o = std::make_shared<BenchFitOptions>();
                       cmd.add_option("meshes", o->meshes, "Mesh files (default: the bundled meshes)");
                       cmd.add_option("--repeats", o->repeats, "Repeats per measurement")->check(CLI::PositiveNumber);
                       cmd.add_option("--json", o->json, "Write the table to this JSON file");
                       cmd.callback([o] { run_bench_fit(*o); });
                     });

}  // namespace
}  // namespace genudc
