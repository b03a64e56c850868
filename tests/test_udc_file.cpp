// .udc files (udc/udc_file.h), post-processing (udc/postprocess.h) and batch fitting (udc/batch.h).
#include <catch2/catch.hpp>
#include <cmath>
#include <filesystem>
#include <nlohmann/json.hpp>

#include "tensor/fileio.h"
#include "tensor/json_text.h"
#include "udc/batch.h"
#include "udc/extract.h"
#include "udc/fit.h"
#include "udc/mesh_io.h"
#include "udc/postprocess.h"
#include "udc/udc_file.h"
#include "udc_test_util.h"

using namespace genudc;
using udc_test::TempDir;

namespace {

UdcGrid small_fitted_grid() {
  UdcGrid g = fit_udc(read_mesh(udc_test::mesh_dir() + "/cgal_pig.off"), 16);
  g.source = "cgal_pig.off";
  return g;
}

std::string load_error(const std::string& path) {
  try {
    load_udc(path);
  } catch (const FileError& e) {
    return e.what();
  }
  return "";
}

}  // namespace

TEST_CASE("udc_file: save/load round trip is exact, metadata included", "[udc][udc_file]") {
  TempDir d;
  const UdcGrid g = small_fitted_grid();
  const std::string p = d.file("pig.udc");
  save_udc(p, g);
  const UdcGrid r = load_udc(p);
  REQUIRE(r.X == 16);
  REQUIRE(r.F == g.F);
  REQUIRE(r.V == g.V);
  REQUIRE(r.transform == g.transform);  // 17 significant digits: bit-exact doubles
  REQUIRE(r.source == "cgal_pig.off");
  const SafeTensors st = load_safetensors(p);
  REQUIRE(st.meta(kUdcFormatKey) == "1");
  REQUIRE(st.meta("resolution") == "16");
}

TEST_CASE("udc_file: the loader rejects bad content with one clear error", "[udc][udc_file]") {
  TempDir d;
  const UdcGrid g = small_fitted_grid();
  struct Case {
    std::string name, expect;
    std::function<void(UdcGrid&)> bad_grid;         // applied before conversion, or
    std::function<void(SafeTensors&)> bad_metadata;  // applied to the container
  };
  const std::vector<Case> cases = {
      {"f2", "is not 0 or 1", [](UdcGrid& x) { x.F[x.at(0, 3, 5, 5)] = 2; }, nullptr},
      {"padding", "non-inner (padding) edge", [](UdcGrid& x) { x.F[x.at(0, 3, 0, 5)] = 1; }, nullptr},
      {"vnan", "is not finite", [](UdcGrid& x) { x.V[17] = NAN; }, nullptr},
      {"vrange", "outside [0, 1]", [](UdcGrid& x) { x.V[5] = 1.5f; }, nullptr},
      {"scale", "must be positive", nullptr, [](SafeTensors& st) { st.metadata["transform_scale"] = "-2"; }},
      {"scale_nan", "not a finite number", nullptr, [](SafeTensors& st) { st.metadata["transform_scale"] = "nan"; }},
      {"offset", "3 numbers", nullptr, [](SafeTensors& st) { st.metadata["transform_offset"] = "1 2"; }},
      {"version", "unsupported .udc format version", nullptr, [](SafeTensors& st) { st.metadata[kUdcFormatKey] = "7"; }},
      {"nokey", "not a .udc file", nullptr, [](SafeTensors& st) { st.metadata.erase(kUdcFormatKey); }},
      {"res", "shape", nullptr, [](SafeTensors& st) { st.metadata["resolution"] = "15"; }},
      {"res_bad", "bad resolution", nullptr, [](SafeTensors& st) { st.metadata["resolution"] = "x"; }},
  };
  for (const Case& c : cases) {
    INFO(c.name);
    UdcGrid x = g;
    if (c.bad_grid) c.bad_grid(x);
    SafeTensors out = udc_to_safetensors(x);
    if (c.bad_metadata) c.bad_metadata(out);
    const std::string p = d.file(c.name + ".udc");
    const std::vector<uint8_t> bytes = safetensors_bytes(out);  // unchecked: save_safetensors refuses NaN
    write_file_atomic(p, bytes.data(), bytes.size());
    const std::string err = load_error(p);
    REQUIRE(err.rfind(p + ": ", 0) == 0);
    REQUIRE_THAT(err, Catch::Contains(c.expect));
  }
  // Wrong dtype and truncation are caught too.
  SafeTensors st = udc_to_safetensors(g);
  SafeTensors wrong;
  wrong.metadata = st.metadata;
  std::vector<float> f32(g.F.begin(), g.F.end());
  wrong.add("F", DType::F32, {3, 16, 16, 16}, f32.data());
  wrong.add("V", DType::F32, {3, 16, 16, 16}, g.V.data());
  save_safetensors(d.file("dtype.udc"), wrong);
  REQUIRE_THAT(load_error(d.file("dtype.udc")), Catch::Contains("dtype"));
  save_udc(d.file("full.udc"), g);
  std::vector<uint8_t> bytes = read_file_bytes(d.file("full.udc"));
  bytes.resize(bytes.size() - 100);
  write_file_atomic(d.file("trunc.udc"), bytes.data(), bytes.size());
  REQUIRE_THAT(load_error(d.file("trunc.udc")), Catch::Contains("trunc.udc"));
  REQUIRE_FALSE(load_error(d.file("trunc.udc")).empty());
}

TEST_CASE("postprocess: isolated and dangling quads go, a one-quad hole is filled", "[udc][postprocess]") {
  UdcGrid g = fit_udc(read_mesh(udc_test::mesh_dir() + "/cgal_cow.off"), 32);
  const std::vector<uint8_t> original = g.F;
  // Nothing to do on a clean closed surface? At least pass A must not eat real surface: count it.
  UdcGrid clean = g;
  const PostprocessStats s0 = postprocess_flags(clean);
  REQUIRE(s0.removed < g.flagged_edges() / 100);
  // An isolated quad far from the surface is removed; a removed surface quad is put back.
  UdcGrid h = clean;
  h.F[h.at(0, 1, 1, 1)] = 1;  // isolated, in a corner of the grid
  size_t hole = 0;
  for (size_t e = 0; e < h.F.size() && !hole; ++e)
    if (h.F[e] && e > h.at(0, 10, 0, 0)) hole = e;
  REQUIRE(hole != 0);
  h.F[hole] = 0;
  const PostprocessStats s = postprocess_flags(h);
  REQUIRE(h.F[h.at(0, 1, 1, 1)] == 0);
  REQUIRE(h.F[hole] == 1);
  REQUIRE(s.removed >= 1);
  REQUIRE(s.added >= 1);
}

TEST_CASE("batch: a folder of good and bad meshes writes the good ones and reports each error", "[udc][batch]") {
  TempDir in, out;
  std::filesystem::create_directories(in.path / "sub");
  std::filesystem::copy_file(udc_test::mesh_dir() + "/cgal_pig.off", in.file("pig.off"));
  std::filesystem::copy_file(udc_test::mesh_dir() + "/assimp_3DSMaxExport.STL", in.file("sub/max.STL"));
  in.write("empty.obj", "");
  in.write("sub/nan.obj", "v 0 0 nan\nv 1 0 0\nv 0 1 0\nf 1 2 3\n");
  in.write("sub/huge.off", "OFF\n3 1 0\n0 0 1e30\n1 0 0\n0 1 0\n3 0 1 2\n");
  in.write("noface.obj", "v 0 0 0\n");
  in.write("range.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9\n");
  in.write("readme.txt", "not a mesh, skipped");
  const std::string max = read_file_text(udc_test::mesh_dir() + "/assimp_3DSMaxExport.STL");
  in.write("trunc.stl", max.substr(0, 5000));
  const std::vector<std::string> files = collect_mesh_inputs({in.path.string(), in.file("missing.ply")});
  REQUIRE(files.size() == 9);
  const std::vector<FitRecord> rec = fit_batch(files, out.file("udc"), 16, false);
  std::map<std::string, const FitRecord*> by_name;
  for (const FitRecord& r : rec) by_name[std::filesystem::path(r.file).filename().string()] = &r;
  REQUIRE(by_name.at("pig.off")->ok);
  REQUIRE(by_name.at("max.STL")->ok);
  REQUIRE(by_name.at("pig.off")->flagged_edges > 0);
  const std::map<std::string, std::string> expect = {{"empty.obj", "empty file"},
                                                     {"nan.obj", "NaN or infinite"},
                                                     {"huge.off", "exceeds 1e15"},
                                                     {"noface.obj", "no faces"},
                                                     {"range.obj", "out of range"},
                                                     {"trunc.stl", "truncated binary STL"},
                                                     {"missing.ply", "No such file"}};
  for (const auto& e : expect) {
    INFO(e.first);
    const FitRecord& r = *by_name.at(e.first);
    REQUIRE_FALSE(r.ok);
    REQUIRE_THAT(r.error, Catch::Contains(e.first) && Catch::Contains(e.second));
    REQUIRE(r.output.empty());
  }
  // The good ones are on disk and load; nothing else (no temp files) is left in the folder.
  REQUIRE(load_udc(out.file("udc/pig.udc")).F == fit_udc(read_mesh(in.file("pig.off")), 16).F);
  REQUIRE(load_udc(out.file("udc/max.udc")).X == 16);
  size_t n_files = 0;
  for (const auto& e : std::filesystem::directory_iterator(out.file("udc"))) n_files += e.is_regular_file();
  REQUIRE(n_files == 2);
  const nlohmann::json j = nlohmann::json::parse(fit_summary_json(rec, 16));
  REQUIRE(j["ok"] == 2);
  REQUIRE(j["failed"] == 7);
  for (const char* key : {"file", "ok", "error", "faces", "flagged_edges", "vertices", "load_ms", "fit_ms", "output"})
    REQUIRE(j["meshes"][0].contains(key));
}

TEST_CASE("json output: strings that are not UTF-8 become U+FFFD, never an exception", "[udc][json][hostile]") {
  const std::string raw = "chair\xff\xfe.obj";  // a file name with raw bytes
  const nlohmann::json j = {{"file", raw}, {"error", raw + ": bad"}};
  REQUIRE_THROWS(j.dump(2));  // what nlohmann does by default (type_error.316)
  std::string text;
  REQUIRE_NOTHROW(text = json_text(j, 2));
  REQUIRE_THAT(text, Catch::Contains("chair\xef\xbf\xbd\xef\xbf\xbd.obj"));
  REQUIRE(nlohmann::json::parse(text)["file"] == "chair\xef\xbf\xbd\xef\xbf\xbd.obj");
  REQUIRE(json_text(nlohmann::json{{"a", 1}}) == "{\"a\":1}");

  // The fit summary and a .udc whose source name has raw bytes.
  FitRecord r;
  r.file = "in/" + raw;
  r.error = r.file + ": empty file";
  REQUIRE(nlohmann::json::parse(fit_summary_json({r}, 16))["meshes"][0]["file"] == "in/chair\xef\xbf\xbd\xef\xbf\xbd.obj");
  TempDir d;
  UdcGrid g = small_fitted_grid();
  g.source = raw;
  save_udc(d.file("a.udc"), g);
  REQUIRE(load_udc(d.file("a.udc")).source == "chair\xef\xbf\xbd\xef\xbf\xbd.obj");
}
