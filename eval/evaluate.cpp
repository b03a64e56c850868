#include "evaluate.h"

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <filesystem>

#include "chamfer.h"
#include "distribution.h"
#include "jsd.h"
#include "shape_quality.h"
#include "tensor/fileio.h"
#include "tensor/progress.h"
#include "udc/extract.h"
#include "udc/mesh_io.h"
#include "udc/udc_file.h"

namespace genudc {

namespace {

double seconds_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

// A seed per (run seed, set, shape index): the same file gets the same points in every run.
uint64_t shape_seed(uint64_t seed, uint64_t tag, size_t index) {
  uint64_t x = seed * 0x9E3779B97F4A7C15ull ^ (tag << 48) ^ (uint64_t(index) * 0xBF58476D1CE4E5B9ull);
  x ^= x >> 31;
  return x;
}

PointCloud cloud_of_points(PointCloud pc, int points, Rng& rng, const std::string& path) {
  if (int(pc.size()) == points) return pc;
  if (int(pc.size()) < points)
    throw FileError(path, "has " + std::to_string(pc.size()) + " points, fewer than --points " + std::to_string(points));
  for (int i = 0; i < points; ++i) std::swap(pc[i], pc[i + rng.below(pc.size() - i)]);  // seeded subset
  pc.resize(points);
  return pc;
}

}  // namespace

bool is_shape_mesh_file(const std::string& path) { return is_mesh_file(path) || file_extension(path) == "udc"; }

TriMesh read_shape_mesh(const std::string& path) {
  if (file_extension(path) != "udc") return read_mesh(path);
  TriMesh m = extract_mesh(load_udc(path));
  m.source = path;
  if (m.faces.empty()) throw FileError(path, "the UDC grid has no flagged edges (empty mesh)");
  return m;
}

std::vector<std::string> list_shape_files(const std::string& dir) {
  namespace fs = std::filesystem;
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) throw FileError(dir, "not a folder");
  std::vector<std::string> out;
  for (const auto& e : fs::directory_iterator(dir, ec)) {
    const std::string p = e.path().string();
    if (is_shape_mesh_file(p) || is_point_cloud_path(p)) check_not_broken_symlink(p);
    if (!e.is_regular_file()) continue;
    if (skip_stale_temporary(p)) continue;
    if (is_shape_mesh_file(p) || is_point_cloud_path(p)) out.push_back(p);
  }
  if (ec) throw FileError(dir, ec.message());
  std::sort(out.begin(), out.end());
  // `genudc sample` writes each shape twice, NAME.udc and NAME.obj: count it once, as the mesh.
  std::set<std::string> mesh_stems;
  for (const std::string& p : out)
    if (fs::path(p).extension() != ".udc") mesh_stems.insert(fs::path(p).replace_extension().string());
  const size_t before = out.size();
  out.erase(std::remove_if(out.begin(), out.end(),
                           [&](const std::string& p) {
                             return fs::path(p).extension() == ".udc" && mesh_stems.count(fs::path(p).replace_extension().string());
                           }),
            out.end());
  if (out.size() < before)
    std::fprintf(stderr, "eval: %s: %zu shapes are there as a mesh and as a .udc grid; using the meshes\n", printable(dir).c_str(),
                 before - out.size());
  if (out.empty()) throw FileError(dir, "no meshes (.obj .off .ply .stl .udc) or point clouds (.npy .xyz) in the folder");
  return out;
}

std::vector<std::string> drop_empty_grids(std::vector<std::string>& paths) {
  std::vector<std::string> kept, empty;
  for (const std::string& p : paths) {
    bool is_empty = false;
    if (file_extension(p) == "udc") {
      const UdcGrid g = load_udc(p);
      is_empty = std::all_of(g.F.begin(), g.F.end(), [](uint8_t f) { return f == 0; });
    }
    (is_empty ? empty : kept).push_back(p);
  }
  paths = kept;
  return empty;
}

EvalSet load_eval_set(const std::string& name, const std::vector<std::string>& paths, const EvalProtocol& p, uint64_t tag,
                      bool progress) {
  EvalSet s;
  s.name = name;
  s.paths = paths;
  s.clouds.resize(paths.size());
  s.meshes.resize(paths.size());
  s.from_mesh.assign(paths.size(), false);
  Progress bar("load " + name, int64_t(paths.size()), progress);
  std::string error;
#pragma omp parallel for schedule(static)
  for (long long i = 0; i < (long long)paths.size(); ++i) {
    try {
      Rng rng(shape_seed(p.seed, tag, size_t(i)));
      if (is_point_cloud_path(paths[i])) {
        s.clouds[i] = cloud_of_points(read_point_cloud(paths[i]), p.points, rng, paths[i]);
      } else {
        s.meshes[i] = read_shape_mesh(paths[i]);
        s.clouds[i] = sample_surface(s.meshes[i], p.points, rng);
        s.from_mesh[i] = true;
      }
      normalize_cloud(s.clouds[i], p.norm, s.from_mesh[i]);
    } catch (const std::exception& e) {
#pragma omp critical(genudc_eval_load)
      if (error.empty()) error = e.what();
    }
    bar.tick();
  }
  bar.finish();
  if (!error.empty()) throw std::runtime_error(error);
  if (p.metrics.count("lfd"))
    for (size_t i = 0; i < paths.size(); ++i)
      if (!s.from_mesh[i]) throw FileError(paths[i], "LFD needs meshes, this is a point cloud (drop lfd from --metrics)");
  return s;
}

EvalSet make_eval_set(const std::string& name, const std::vector<TriMesh>& meshes, const EvalProtocol& p, uint64_t tag) {
  EvalSet s;
  s.name = name;
  s.meshes = meshes;
  s.from_mesh.assign(meshes.size(), true);
  s.clouds.resize(meshes.size());
#pragma omp parallel for schedule(static)
  for (long long i = 0; i < (long long)meshes.size(); ++i) {
    Rng rng(shape_seed(p.seed, tag, size_t(i)));
    s.clouds[i] = sample_surface(meshes[i], p.points, rng);
    normalize_cloud(s.clouds[i], p.norm, true);
  }
  for (const TriMesh& m : meshes) s.paths.push_back(m.source);
  return s;
}

EvalResult evaluate(const EvalSet& gen, const EvalSet& ref, const EvalProtocol& p, bool progress) {
  const int ng = int(gen.clouds.size()), nr = int(ref.clouds.size());
  if (ng < 1 || nr < 1) throw std::invalid_argument("eval: both sets need at least one shape");
  EvalResult r;
  // The three matrices of one distance, then MMD / COV (from gen-ref) and 1-NNA.
  auto set_metrics = [&](const std::string& key, auto&& matrix) {
    const auto t0 = std::chrono::steady_clock::now();
    const int64_t pairs = int64_t(ng) * (ng - 1) / 2 + int64_t(nr) * (nr - 1) / 2 + int64_t(ng) * nr;
    Progress bar(key + " matrices", pairs, progress);
    const std::vector<double> d_gr = matrix(0, &bar), d_gg = matrix(1, &bar), d_rr = matrix(2, &bar);
    bar.finish();
    const MmdCov mc = mmd_cov(d_gr, ng, nr);
    r.values["mmd_" + key] = mc.mmd;
    r.values["cov_" + key] = mc.cov;
    r.values["nna_" + key] = one_nna(d_rr, d_gg, d_gr, ng, nr);
    if (nr >= 2 && key != "lfd") {
      const Novelty nv = novelty(d_rr, d_gr, ng, nr);
      r.values["nn_gen_median_" + key] = nv.nn_gen_median;
      r.values["nn_ref_median_" + key] = nv.nn_ref_median;
      if (nv.nn_ref_median > 0) r.values["novelty_" + key] = nv.ratio;
      r.values["copy_share_" + key] = nv.copy_share;
      r.values["copy_threshold_" + key] = nv.copy_threshold;
    }
    r.seconds[key] = seconds_since(t0);
  };
  if (p.metrics.count("cd")) {
    std::vector<ChamferCloud> g, f;
    for (const PointCloud& c : gen.clouds) g.push_back(chamfer_prepare(c));
    for (const PointCloud& c : ref.clouds) f.push_back(chamfer_prepare(c));
    set_metrics("cd", [&](int which, Progress* bar) {
      return which == 0 ? chamfer_matrix(g, f, false, bar) : which == 1 ? chamfer_matrix(g, g, true, bar) : chamfer_matrix(f, f, true, bar);
    });
  }
  if (p.metrics.count("emd")) {
    set_metrics("emd", [&](int which, Progress* bar) {
      const auto& a = which == 2 ? ref.clouds : gen.clouds;
      const auto& b = which == 1 ? gen.clouds : ref.clouds;
      return emd_matrix(a, b, which != 0, p.emd, bar);
    });
  }
  if (p.metrics.count("lfd")) {
    const auto t0 = std::chrono::steady_clock::now();
    Progress bar("lfd render", ng + nr, progress);
    const std::vector<LfdDescriptor> g = lfd_descriptors(gen.meshes, p.lfd, &bar), f = lfd_descriptors(ref.meshes, p.lfd, &bar);
    bar.finish();
    r.seconds["lfd_render"] = seconds_since(t0);
    set_metrics("lfd", [&](int which, Progress* b) {
      return which == 0 ? lfd_matrix(g, f, false, b) : which == 1 ? lfd_matrix(g, g, true, b) : lfd_matrix(f, f, true, b);
    });
    r.seconds["lfd"] += r.seconds["lfd_render"];
  }
  if (p.metrics.count("clean")) {
    for (size_t i = 0; i < gen.meshes.size(); ++i)
      if (!gen.from_mesh[i]) throw FileError(gen.paths[i], "clean needs meshes, this is a point cloud");
    const Cleanliness c = cleanliness(gen.meshes);
    r.values["clean_median"] = c.median;
    r.values["clean_mean"] = c.mean;
    r.values["clean_share_le_1pct"] = c.share_at_most_1pct;
  }
  if (p.metrics.count("upright")) {
    const auto t0 = std::chrono::steady_clock::now();
    r.values["upright"] = upright_fraction(gen.clouds, ref.clouds, p.up_axis);
    r.seconds["upright"] = seconds_since(t0);
  }
  if (p.metrics.count("jsd")) {
    const auto t0 = std::chrono::steady_clock::now();
    r.values["jsd"] = jsd_between_sets(gen.clouds, ref.clouds);
    r.seconds["jsd"] = seconds_since(t0);
  }
  return r;
}

std::string format_table(const EvalResult& r, const std::string& row_name) {
  auto cell = [&](const std::string& key, double scale, const char* fmt) {
    const auto it = r.values.find(key);
    if (it == r.values.end()) return std::string("-");
    char buf[32];
    std::snprintf(buf, sizeof buf, fmt, it->second * scale);
    return std::string(buf);
  };
  const std::vector<std::string> cells = {
      cell("mmd_cd", 1e3, "%.3f"), cell("mmd_emd", 10, "%.3f"), cell("mmd_lfd", 1, "%.0f"),
      cell("cov_cd", 100, "%.2f"), cell("cov_emd", 100, "%.2f"), cell("cov_lfd", 100, "%.2f"),
      cell("nna_cd", 100, "%.2f"), cell("nna_emd", 100, "%.2f"), cell("nna_lfd", 100, "%.2f"),
      cell("jsd", 1e3, "%.3f")};
  std::string out;
  char line[512];
  std::snprintf(line, sizeof line, "%-12s | %-26s | %-23s | %-23s | %s\n", "", "MMD", "COV (%)", "1-NNA (%)", "JSD");
  out += line;
  std::snprintf(line, sizeof line, "%-12s | %8s %8s %8s | %7s %7s %7s | %7s %7s %7s | %8s\n", "", "CDx1e3", "EMDx10", "LFD", "CD",
                "EMD", "LFD", "CD", "EMD", "LFD", "x1e3");
  out += line;
  std::snprintf(line, sizeof line, "%-12s | %8s %8s %8s | %7s %7s %7s | %7s %7s %7s | %8s\n", row_name.c_str(), cells[0].c_str(),
                cells[1].c_str(), cells[2].c_str(), cells[3].c_str(), cells[4].c_str(), cells[5].c_str(), cells[6].c_str(),
                cells[7].c_str(), cells[8].c_str(), cells[9].c_str());
  out += line;
  if (r.values.count("copy_share_cd")) {
    std::snprintf(line, sizeof line,
                  "%-12s | memorisation (CD x1e3): nearest reference median %s vs references' own %s (ratio %s), copies %s %%\n", "",
                  cell("nn_gen_median_cd", 1e3, "%.3f").c_str(), cell("nn_ref_median_cd", 1e3, "%.3f").c_str(),
                  cell("novelty_cd", 1, "%.2f").c_str(), cell("copy_share_cd", 100, "%.1f").c_str());
    out += line;
  }
  if (r.values.count("clean_median") || r.values.count("upright")) {
    std::snprintf(line, sizeof line, "%-12s | small pieces: median %s %%, mean %s %%, shapes <= 1 %%: %s %% | upright %s %%\n", "",
                  cell("clean_median", 100, "%.2f").c_str(), cell("clean_mean", 100, "%.2f").c_str(),
                  cell("clean_share_le_1pct", 100, "%.1f").c_str(), cell("upright", 100, "%.1f").c_str());
    out += line;
  }
  return out;
}

}  // namespace genudc
