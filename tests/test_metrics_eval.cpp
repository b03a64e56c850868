// The evaluation protocol end to end: loading folders, seeds, the metric keys.
#include <catch2/catch.hpp>
#include <cmath>
#include <cstdio>
#include <filesystem>

#include "tensor/fileio.h"
#include "udc/mesh_io.h"
#include "udc/udc_file.h"
#include "eval/evaluate.h"

using namespace genudc;

namespace {

TriMesh box(double sx, double sy, double sz) {
  TriMesh m;
  for (int i = 0; i < 8; ++i) m.vertices.push_back({i & 1 ? sx : -sx, i & 2 ? sy : -sy, i & 4 ? sz : -sz});
  const int q[6][4] = {{0, 1, 3, 2}, {4, 6, 7, 5}, {0, 4, 5, 1}, {2, 3, 7, 6}, {0, 2, 6, 4}, {1, 5, 7, 3}};
  for (const auto& f : q) {
    m.faces.push_back({f[0], f[1], f[2]});
    m.faces.push_back({f[0], f[2], f[3]});
  }
  m.source = "box";
  return m;
}

}  // namespace

TEST_CASE("eval: same seed gives the same numbers, another seed other samples", "[metrics]") {
  EvalProtocol p;
  p.points = 256;
  p.lfd.image_px = 48;
  const std::vector<TriMesh> gen = {box(1, 1, 1), box(1, 0.5, 0.3), box(0.2, 1, 0.4)};
  const std::vector<TriMesh> ref = {box(1, 0.9, 1), box(1, 0.4, 0.3), box(0.3, 1, 0.3), box(1, 1, 0.1)};
  auto run = [&](uint64_t seed) {
    EvalProtocol q = p;
    q.seed = seed;
    return evaluate(make_eval_set("gen", gen, q, 1), make_eval_set("ref", ref, q, 2), q, false).values;
  };
  const auto a = run(7), b = run(7), c = run(8);
  for (const char* k : {"mmd_cd", "mmd_emd", "mmd_lfd", "cov_cd", "cov_emd", "cov_lfd", "nna_cd", "nna_emd", "nna_lfd", "jsd"})
    REQUIRE(a.count(k) == 1);
  REQUIRE(a == b);
  REQUIRE(a.at("mmd_cd") != c.at("mmd_cd"));
  REQUIRE(a.at("mmd_lfd") == c.at("mmd_lfd"));  // LFD does not sample
  for (const auto& [k, v] : a) {
    REQUIRE(std::isfinite(v));
    if (k.rfind("cov_", 0) == 0 || k.rfind("nna_", 0) == 0) REQUIRE((v >= 0 && v <= 1));
  }
}

TEST_CASE("eval: folders of meshes and point clouds, with clear errors", "[metrics]") {
  namespace fs = std::filesystem;
  const fs::path dir = fs::temp_directory_path() / "genudc_test_eval_dir";
  fs::remove_all(dir);
  fs::create_directories(dir);
  write_mesh((dir / "a.obj").string(), box(1, 0.5, 0.5));
  std::string xyz;
  for (int i = 0; i < 64; ++i) xyz += std::to_string(i * 0.01) + " " + std::to_string(std::sin(i * 0.3)) + " 0.5\n";
  write_file_atomic((dir / "b.xyz").string(), xyz);
  write_file_atomic((dir / "notes.txt").string(), std::string("ignored"));
  const std::vector<std::string> files = list_shape_files(dir.string());
  REQUIRE(files.size() == 2);  // sorted, the .txt skipped
  REQUIRE(files[0].find("a.obj") != std::string::npos);
  EvalProtocol p;
  p.points = 64;
  p.metrics = {"cd", "emd", "jsd"};
  const EvalSet s = load_eval_set("gen", files, p, 1, false);
  REQUIRE(s.clouds[0].size() == 64);
  REQUIRE(s.from_mesh[0]);
  REQUIRE_FALSE(s.from_mesh[1]);
  float lo = 1e9f, hi = -1e9f;  // paper: the point cloud goes to [-1, 1] along its longest axis (y)
  for (const Vec3f& q : s.clouds[1]) {
    lo = std::min(lo, q[1]);
    hi = std::max(hi, q[1]);
  }
  REQUIRE(lo == Approx(-1));
  REQUIRE(hi == Approx(1));
  p.points = 100;  // more than the point cloud holds
  REQUIRE_THROWS_WITH(load_eval_set("gen", files, p, 1, false), Catch::Contains("b.xyz") && Catch::Contains("fewer"));
  p.points = 64;
  p.metrics = {"lfd"};
  REQUIRE_THROWS_WITH(load_eval_set("gen", files, p, 1, false), Catch::Contains("b.xyz") && Catch::Contains("LFD needs meshes"));
  REQUIRE_THROWS_WITH(list_shape_files((dir / "missing").string()), Catch::Contains("not a folder"));
  fs::remove_all(dir);
}

TEST_CASE("eval: .udc grids are read through extraction", "[metrics]") {
  namespace fs = std::filesystem;
  const fs::path dir = fs::temp_directory_path() / "genudc_test_eval_udc";
  fs::remove_all(dir);
  fs::create_directories(dir);
  UdcGrid g = make_empty_grid(4);
  g.F[g.at(0, 1, 1, 1)] = 1;  // one flagged inner x-edge: one quad, 2 triangles
  g.F[g.at(1, 1, 1, 2)] = 1;
  save_udc((dir / "a.udc").string(), g);
  const std::vector<std::string> files = list_shape_files(dir.string());
  REQUIRE(files.size() == 1);
  const TriMesh m = read_shape_mesh(files[0]);
  REQUIRE(m.faces.size() == 4);
  save_udc((dir / "b.udc").string(), make_empty_grid(4));
  REQUIRE_THROWS_WITH(read_shape_mesh((dir / "b.udc").string()), Catch::Contains("b.udc") && Catch::Contains("no flagged"));
  // A generated set keeps its non-empty grids; the empty ones are handed back to be reported.
  std::vector<std::string> gen = list_shape_files(dir.string());
  REQUIRE(gen.size() == 2);
  const std::vector<std::string> empty = drop_empty_grids(gen);
  REQUIRE(gen == std::vector<std::string>{(dir / "a.udc").string()});
  REQUIRE(empty == std::vector<std::string>{(dir / "b.udc").string()});
  fs::remove_all(dir);
}
