// Hostile input table: one section per class, several examples each. Every bad file is a
// one-line error naming the file and the problem — never a crash, a hang, a bare std::bad_alloc or
// an inf/nan result; no writer puts a NaN or infinity into an output.
#include <catch2/catch.hpp>
#include <sys/stat.h>

#include <cmath>
#include <cstring>
#include <filesystem>
#include <limits>

#include "eval/chamfer.h"
#include "eval/emd.h"
#include "eval/jsd.h"
#include "eval/pointcloud.h"
#include "nn/checkpoint.h"
#include "nn/layers.h"
#include "tensor/fileio.h"
#include "tensor/json_text.h"
#include "tensor/rng.h"
#include "train/run_config.h"
#include "udc/batch.h"
#include "udc/mesh_io.h"
#include "udc/udc_file.h"
#include "npy_bytes.h"
#include "udc_test_util.h"

using namespace genudc;
using udc_test::TempDir;

namespace {

// `fn` must throw; its message must be one line containing every part of `parts`.
template <class Fn>
void require_error(Fn fn, std::initializer_list<std::string> parts) {
  try {
    fn();
  } catch (const std::bad_alloc&) {
    FAIL("bare std::bad_alloc");
  } catch (const std::exception& e) {
    const std::string what = e.what();
    INFO(what);
    REQUIRE(what.find('\n') == std::string::npos);
    for (const std::string& p : parts) REQUIRE_THAT(what, Catch::Contains(p));
    return;
  }
  FAIL("no error");
}

using genudc::testing::npy_bytes;

std::string raw(const void* p, size_t n) { return std::string(static_cast<const char*>(p), n); }

std::string nested(int depth) { return std::string(size_t(depth), '[') + std::string(size_t(depth), ']'); }

// A safetensors file with the given JSON header and `data` bytes after it.
std::string safetensors(const std::string& header, const std::string& data = "") {
  std::string out(8, '\0');
  for (int i = 0; i < 8; ++i) out[size_t(i)] = char((header.size() >> (8 * i)) & 0xFF);
  return out + header + data;
}

UdcGrid small_grid() {
  UdcGrid g = make_empty_grid(4);
  g.F[g.at(0, 1, 1, 1)] = 1;
  return g;
}

}  // namespace

TEST_CASE("hostile: values finite in double but not in float32, or beyond the limits, name the file", "[hostile]") {
  TempDir d;
  const std::string xyz = d.write("big.xyz", "0 0 0\n1e39 0 0\n");
  require_error([&] { read_point_cloud(xyz); }, {xyz, "line 2", "non-finite"});
  const std::string xyz13 = d.write("far.xyz", "0 0 0\n0 -2e13 0\n");
  require_error([&] { read_point_cloud(xyz13); }, {xyz13, "line 2", "exceeds 1e12"});
  const double f8[6] = {0, 0, 0, 0, 0, 1e39};
  const std::string n8 = d.write("big.npy", npy_bytes("<f8", "(2, 3)", raw(f8, sizeof f8)));
  require_error([&] { read_point_cloud(n8); }, {n8, "point 1", "non-finite"});
  const float f4[3] = {std::numeric_limits<float>::quiet_NaN(), 0, 0};
  const std::string n4 = d.write("nan.npy", npy_bytes("<f4", "(1, 3)", raw(f4, sizeof f4)));
  require_error([&] { read_point_cloud(n4); }, {n4, "point 0"});
  const std::string obj = d.write("big.obj", "v 0 0 0\nv 1e39 0 0\nv 0 1 0\nf 1 2 3\n");
  require_error([&] { read_mesh(obj); }, {obj, "line 2", "exceeds 1e15"});

  // .udc: a denormal scale, or a transform mapping the grid beyond 1e15 mesh units
  for (const char* scale : {"1e-310", "1e-20"}) {
    SafeTensors st = udc_to_safetensors(small_grid());
    st.metadata["transform_scale"] = scale;
    const std::string p = d.file(std::string("s") + scale + ".udc");
    save_safetensors(p, st);
    INFO(scale);
    require_error([&] { load_udc(p); }, {p, "transform_scale"});
  }
  SafeTensors st = udc_to_safetensors(small_grid());
  st.metadata["transform_offset"] = "1e300 0 0";
  save_safetensors(d.file("off.udc"), st);
  require_error([&] { load_udc(d.file("off.udc")); }, {d.file("off.udc"), "beyond 1e15"});
}

TEST_CASE("hostile: the metrics refuse non-finite and float-limit clouds instead of crashing or hanging", "[hostile]") {
  PointCloud a(64), b(64);
  for (int i = 0; i < 64; ++i) {
    a[size_t(i)] = {float(i), 0, 0};
    b[size_t(i)] = {0, float(i), 0};
  }
  for (const float bad : {std::numeric_limits<float>::infinity(), std::numeric_limits<float>::quiet_NaN(), 3e38f}) {
    PointCloud x = a;
    x[5][1] = bad;
    INFO(bad);
    require_error([&] { emd_auction(x, b); }, {"emd", "point 5"});
    require_error([&] { emd_exact(b, x); }, {"emd", "point 5"});
    require_error([&] { jsd_between_sets({x}, {b}); }, {"jsd", "point 5"});
    require_error([&] { chamfer_prepare(x); }, {"chamfer", "point 5"});
  }
  // At the limit the auction still settles, with a finite value close to the exact one.
  PointCloud far_a = a, far_b = b;
  for (auto* c : {&far_a, &far_b})
    for (Vec3f& p : *c) p = {p[0] * 1e10f, p[1] * 1e10f - 1e12f, 1e12f};
  const double exact = emd_exact(far_a, far_b), approx = emd_auction(far_a, far_b);
  REQUIRE(std::isfinite(exact));
  REQUIRE(approx == Approx(exact).epsilon(1e-2));
  // Denormal coordinates: tiny but valid.
  PointCloud tiny_a = a, tiny_b = b;
  for (auto* c : {&tiny_a, &tiny_b})
    for (Vec3f& p : *c) p = {p[0] * 1e-40f, p[1] * 1e-40f, 0};
  REQUIRE(std::isfinite(emd_auction(tiny_a, tiny_b)));
}

TEST_CASE("hostile: no output holds NaN or infinity", "[hostile]") {
  TempDir d;
  require_error([&] { json_text(nlohmann::json{{"cd", {1.0, std::nan("")}}}); }, {"NaN or infinite", "/cd/1"});
  require_error([&] { json_text(nlohmann::json{{"x", INFINITY}}, 2); }, {"/x"});
  // An undefined metric is written as null (the round trip's edge Chamfer without output edge samples).
  REQUIRE(json_text(nlohmann::json{{"ecd", json_number_or_null(std::nan(""))}, {"cd", json_number_or_null(0.5)}}) ==
          R"({"cd":0.5,"ecd":null})");
  TriMesh m;
  m.vertices = {{0, 0, 0}, {1, NAN, 0}, {0, 1, 0}};
  m.faces = {{0, 1, 2}};
  require_error([&] { write_mesh(d.file("m.obj"), m); }, {d.file("m.obj"), "vertex 1"});
  UdcGrid g = small_grid();
  g.V[7] = NAN;
  require_error([&] { save_udc(d.file("g.udc"), g); }, {d.file("g.udc"), "'V' element 7"});
  g = small_grid();
  g.transform.scale = INFINITY;
  require_error([&] { save_udc(d.file("g.udc"), g); }, {d.file("g.udc"), "transform"});
  REQUIRE(std::filesystem::is_empty(d.path));
}

TEST_CASE("hostile: deeply nested JSON is an error, not a stack overflow", "[hostile]") {
  TempDir d;
  const std::string deep = nested(100000);
  const std::string cfg = d.write("deep.json", "{\"name\": " + deep + "}");
  require_error([&] { load_run_config(cfg); }, {cfg, "nested deeper than 64"});
  require_error([&] { run_config_from_json_text("{\"model\": {\"vae\": " + deep + "}}", "c.json"); }, {"c.json"});
  const std::string st = d.write("deep.safetensors", safetensors(deep));
  require_error([&] { load_safetensors(st); }, {st, "nested deeper"});
  // a checkpoint whose metadata config nests 10^5 levels
  Rng rng(1);
  nn::Linear lin(nn::LinearOptions(2, 2), rng);
  const std::string ck = d.file("deep.ckpt");
  nn::save_checkpoint(ck, lin, {{"config", deep}});
  nn::LoadOptions lo;
  lo.expected_config = "{\"a\": 1}";
  require_error([&] { nn::load_checkpoint(ck, lin, lo); }, {ck, "config", "nested deeper"});
  REQUIRE(parse_json_bounded(nested(kMaxJsonDepth)).is_array());  // the limit itself is fine
}

TEST_CASE("hostile: declared sizes are checked against the file before allocating", "[hostile]") {
  TempDir d;
  const std::string ply = d.write("huge.ply",
                                  "ply\nformat binary_little_endian 1.0\nelement vertex 2000000000\nproperty double x\n"
                                  "property double y\nproperty double z\nelement face 1\n"
                                  "property list uchar int vertex_indices\nend_header\n" + std::string(64, '\0'));
  require_error([&] { read_mesh(ply); }, {ply, "2000000000", "data bytes"});
  const std::string off = d.write("huge.off", "OFF\n100000000 1 0\n0 0 0\n");
  require_error([&] { read_mesh(off); }, {off, "exceed"});
  const std::string np = d.write("huge.npy", npy_bytes("<f4", "(4611686018427387904, 3)", std::string(12, '\0')));
  require_error([&] { read_point_cloud(np); }, {np, "truncated"});
  for (const char* shape : {"[4611686018427387904, 4611686018427387904]", "[4611686018427387904]", "[1,1,1,1,1,1,1,1,1]"}) {
    INFO(shape);
    const std::string p = d.write("huge.safetensors", safetensors(std::string("{\"t\": {\"dtype\": \"F32\", \"shape\": ") +
                                                                  shape + ", \"data_offsets\": [0, 0]}}"));
    require_error([&] { load_safetensors(p); }, {p, "'t'"});
  }
  // run config sizes
  require_error([&] { run_config_from_json_text(R"({"train": {"vae": {"batch_size": 1000000000}}})", "c.json"); },
                {"c.json", "train.vae.batch_size"});
  require_error([&] { run_config_from_json_text(R"({"train": {"vae": {"steps": 100000000000}}})", "c.json"); },
                {"c.json", "train.vae.steps"});
  require_error([&] { run_config_from_json_text(R"({"model": {"resolution": 65536}})", "c.json"); },
                {"c.json", "model.resolution"});
  require_error([&] { run_config_from_json_text(R"({"model": {"vae": {"base_channels": 4096}}})", "c.json"); },
                {"c.json", "model.vae.channel_mults", "width"});
}

TEST_CASE("hostile: devices, FIFOs, broken links and size limits are errors, not hangs", "[hostile]") {
  TempDir d;
  require_error([&] { read_file_bytes("/dev/zero"); }, {"/dev/zero", "not a regular file"});
  const std::string fifo = d.file("pipe.obj");
  REQUIRE(::mkfifo(fifo.c_str(), 0600) == 0);
  require_error([&] { read_mesh(fifo); }, {fifo, "not a regular file"});  // returns at once, no writer needed
  require_error([&] { read_file_bytes(d.path.string()); }, {"is a directory"});
  d.write("good.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n");
  std::filesystem::create_symlink(d.file("gone.obj"), d.file("link.obj"));
  require_error([&] { read_mesh(d.file("link.obj")); }, {d.file("link.obj"), "broken symbolic link"});
  std::filesystem::remove(fifo);
  require_error([&] { collect_mesh_inputs({d.path.string()}); }, {d.file("link.obj"), "broken symbolic link"});
}

TEST_CASE("hostile: PLY and OFF with more data than the header declares, or truncated, are errors", "[hostile]") {
  TempDir d;
  const std::string head = "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
                           "element face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n";
  REQUIRE(read_mesh(d.write("ok.ply", head)).faces.size() == 1);
  const std::string extra = d.write("extra.ply", head + "3 0 2 1\n");
  require_error([&] { read_mesh(extra); }, {extra, "data after the elements"});
  TriMesh tri;
  tri.vertices = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}};
  tri.faces = {{0, 1, 2}, {0, 2, 1}};
  std::vector<uint8_t> bin = mesh_to_ply(tri);
  const std::string bin_s(bin.begin(), bin.end());
  const size_t at = bin_s.find("element face 2");
  std::string fewer = bin_s;
  fewer[at + 13] = '1';
  const std::string binf = d.write("fewer.ply", fewer);
  require_error([&] { read_mesh(binf); }, {binf, "data after the elements"});
  const std::string trunc = d.write("trunc.ply", bin_s.substr(0, bin_s.size() - 5));
  require_error([&] { read_mesh(trunc); }, {trunc, "truncated"});
  const std::string off = d.write("extra.off", "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n3 0 2 1\n");
  require_error([&] { read_mesh(off); }, {off, "line 7", "data after the 1 faces"});
}

TEST_CASE("hostile: messages quoting file bytes stay on one line", "[hostile]") {
  TempDir d;
  const std::string obj = d.write("ctl.obj", "v 0 0 \x1b[2Jboom\nv 1 0 0\n");
  require_error([&] { read_mesh(obj); }, {obj, "\\x1b"});
  const std::string ply = d.write("ctl.ply", "ply\nformat ascii 1.0\nb\x02z line\n");
  require_error([&] { read_mesh(ply); }, {ply, "'b\\x02z'"});
  REQUIRE(printable("a\nb\x7f\t") == "a\\x0ab\\x7f\\x09");
  REQUIRE(std::string(FileError("x\ny", "p\nq").what()) == "x\\x0ay: p\\x0aq");
}
