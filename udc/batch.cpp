#include "batch.h"

#include <algorithm>
#include <chrono>
#include <filesystem>
#include <map>
#include <nlohmann/json.hpp>

#include "fit.h"
#include "mesh_io.h"
#include "tensor/fileio.h"
#include "tensor/json_text.h"
#include "tensor/progress.h"
#include "udc_file.h"

namespace genudc {

namespace fs = std::filesystem;

std::vector<std::string> collect_mesh_inputs(const std::vector<std::string>& inputs) {
  std::vector<std::string> out;
  for (const std::string& in : inputs) {
    std::error_code ec;
    if (!fs::is_directory(in, ec)) {
      out.push_back(in);
      continue;
    }
    std::vector<std::string> found;
    for (auto it = fs::recursive_directory_iterator(in, fs::directory_options::skip_permission_denied, ec);
         !ec && it != fs::recursive_directory_iterator(); it.increment(ec)) {
      if (is_mesh_file(it->path().string())) check_not_broken_symlink(it->path().string());
      if (it->is_regular_file(ec) && !skip_stale_temporary(it->path().string()) && is_mesh_file(it->path().string()))
        found.push_back(it->path().string());
    }
    std::sort(found.begin(), found.end());
    out.insert(out.end(), found.begin(), found.end());
  }
  return out;
}

namespace {

double ms_between(std::chrono::steady_clock::time_point a, std::chrono::steady_clock::time_point b) {
  return std::chrono::duration<double, std::milli>(b - a).count();
}

FitRecord fit_one(const std::string& file, const std::string& output, int X, const FitOptions& options) {
  FitRecord r;
  r.file = file;
  try {
    const auto t0 = std::chrono::steady_clock::now();
    const TriMesh mesh = read_mesh(file);
    const auto t1 = std::chrono::steady_clock::now();
    FitStats st;
    static thread_local UdcGrid grid;  // reused: fresh pages cost more than a fit
    fit_udc_into(mesh, X, normalization_for(mesh, X), grid, &st, options);
    const auto t2 = std::chrono::steady_clock::now();
    grid.source = fs::path(file).filename().string();
    save_udc(output, grid);
    r.faces = int64_t(mesh.faces.size());
    r.flagged_edges = st.flagged_edges;
    r.vertices = st.used_cubes;
    r.load_ms = ms_between(t0, t1);
    r.fit_ms = ms_between(t1, t2);
    r.output = output;
    r.ok = true;
  } catch (const std::exception& e) {
    r.error = e.what();
  }
  return r;
}

}  // namespace

std::vector<FitRecord> fit_batch(const std::vector<std::string>& files, const std::string& out_dir, int X,
                                 bool show_progress, int64_t first, int64_t last, const FitOptions& options) {
  std::error_code ec;
  fs::create_directories(out_dir, ec);
  if (!fs::is_directory(out_dir)) throw std::runtime_error(out_dir + ": cannot create output folder");
  // Output names; a second input with the same stem would overwrite the first: it fails instead.
  std::vector<std::string> outputs(files.size());
  std::map<std::string, std::string> taken;
  std::vector<FitRecord> records(files.size());
  for (size_t i = 0; i < files.size(); ++i) {
    outputs[i] = (fs::path(out_dir) / (fs::path(files[i]).stem().string() + ".udc")).string();
    auto it = taken.emplace(outputs[i], files[i]);
    if (!it.second) {
      records[i].file = files[i];
      records[i].error = files[i] + ": output " + outputs[i] + " already comes from " + it.first->second;
      outputs[i].clear();
    }
  }
  if (last < 0) last = int64_t(files.size());
  Progress progress("fit", last - first, show_progress);
#pragma omp parallel for schedule(static, 1)
  for (int64_t i = first; i < last; ++i) {
    if (!outputs[size_t(i)].empty()) records[size_t(i)] = fit_one(files[size_t(i)], outputs[size_t(i)], X, options);
    progress.tick();
  }
  progress.finish();
  return records;
}

namespace {
nlohmann::json record_json(const FitRecord& r) {
  return {{"file", r.file},       {"ok", r.ok},           {"error", r.error},
          {"faces", r.faces},     {"flagged_edges", r.flagged_edges},
          {"vertices", r.vertices}, {"load_ms", r.load_ms}, {"fit_ms", r.fit_ms},
          {"output", r.output}};
}
}  // namespace

std::string fit_records_to_json(const std::vector<FitRecord>& records) {
  nlohmann::json a = nlohmann::json::array();
  for (const FitRecord& r : records) a.push_back(record_json(r));
  return a.dump();
}

std::vector<FitRecord> fit_records_from_json(const std::string& text) {
  std::vector<FitRecord> out;
  for (const nlohmann::json& j : nlohmann::json::parse(text)) {
    FitRecord r;
    j.at("file").get_to(r.file);
    j.at("ok").get_to(r.ok);
    j.at("error").get_to(r.error);
    j.at("faces").get_to(r.faces);
    j.at("flagged_edges").get_to(r.flagged_edges);
    j.at("vertices").get_to(r.vertices);
    j.at("load_ms").get_to(r.load_ms);
    j.at("fit_ms").get_to(r.fit_ms);
    j.at("output").get_to(r.output);
    out.push_back(r);
  }
  return out;
}

std::string fit_summary_json(const std::vector<FitRecord>& records, int X) {
  nlohmann::json meshes = nlohmann::json::array();
  int64_t ok = 0;
  for (const FitRecord& r : records) {
    ok += r.ok;
    meshes.push_back(record_json(r));
  }
  nlohmann::json j = {{"resolution", X}, {"ok", ok}, {"failed", int64_t(records.size()) - ok}, {"meshes", meshes}};
  return json_text(j, 2) + "\n";
}

}  // namespace genudc
