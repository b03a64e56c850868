// The profiler (tensor/profiler.h): rows per (op, phase) with their calls and flops, nested ops folded
// into the outer one, a Chrome trace whose spans nest, nothing logged while off, checked output paths.
// No timing is asserted.
#include <algorithm>
#include <catch2/catch.hpp>
#include <cstdlib>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <sstream>
#include <vector>

#include "tensor/autograd.h"
#include "tensor/kernels/conv3d.h"
#include "tensor/ops.h"
#include "tensor/profiler.h"
#include "tensor/rng.h"
#include "udc_test_util.h"

using namespace genudc;
using nlohmann::json;
using udc_test::TempDir;

namespace {

constexpr int kC = 8, kX = 16;  // a conv big enough to run threaded (above kSerialWork)

// x (1, 8, 16, 16, 16) -> conv3d 3x3x3 -> group_norm_silu -> mul by itself -> mean, then backward.
Conv3dShape tiny_step() {
  Rng rng(7);
  Tensor x = Tensor::normal({1, kC, kX, kX, kX}, 0, 1, rng).set_requires_grad();
  Tensor w = Tensor::normal({kC, kC, 3, 3, 3}, 0, 0.1f, rng).set_requires_grad();
  Tensor b = Tensor::zeros({kC}).set_requires_grad();
  const Tensor z = group_norm_silu(conv3d(x, w, b, 1, 1), 2, Tensor(), Tensor());
  mean(z * z).backward();
  return Conv3dShape{1, kC, kC, kX, kX, kX, 3, 1, 1};
}

std::map<std::string, profiler::Row> rows_by_name_and_phase(const profiler::Report& r) {
  std::map<std::string, profiler::Row> out;
  for (const profiler::Row& row : r.rows) out[row.name + " " + profiler::phase_name(row.phase)] = row;
  return out;
}

const profiler::Row& row(const std::map<std::string, profiler::Row>& rows, const std::string& key) {
  INFO("row " << key);
  REQUIRE(rows.count(key));
  return rows.at(key);
}

std::string read_text(const std::string& path) {
  std::ifstream in(path);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

}  // namespace

TEST_CASE("profiler: a forward and backward gives one row per op and phase, nested ops folded in") {
  profiler::start();
  const Conv3dShape s = tiny_step();
  profiler::stop();
  const profiler::Report report = profiler::report();
  const auto rows = rows_by_name_and_phase(report);
  for (const char* op : {"conv3d", "group_norm_silu", "mul", "mean"}) {
    CHECK(row(rows, std::string(op) + " fwd").calls == 1);
    CHECK(row(rows, std::string(op) + " bwd").calls == 1);
  }
  CHECK(row(rows, "conv3d fwd").flops == Approx(s.flops()));
  CHECK(row(rows, "conv3d bwd").flops == Approx(2 * s.flops()));  // data and weights
  CHECK(row(rows, "mul fwd").bytes == Approx(3.0 * 4 * kC * kX * kX * kX));
  CHECK(row(rows, "mul bwd").bytes > 0);
  // backward is a group whose own row is the tape walk; mean's backward calls scale, folded into it
  CHECK(row(rows, "backward bwd").group);
  CHECK(row(rows, "backward bwd").calls == 1);
  CHECK_FALSE(rows.count("scale fwd"));
  CHECK_FALSE(rows.count("scale bwd"));
  const bool scale_listed = std::any_of(report.inside.begin(), report.inside.end(), [](const profiler::Inside& in) {
    return in.outer == "mean" && in.phase == profiler::Phase::backward && in.name == "scale" && in.calls == 1;
  });
  CHECK(scale_listed);
  CHECK(row(rows, "conv3d fwd").allocs > 0);
  for (const auto& [key, r] : rows) CHECK(r.seconds >= 0);
}

TEST_CASE("profiler: the Chrome trace parses and its spans nest on each thread") {
  profiler::start();
  tiny_step();
  profiler::stop();
  const json trace = json::parse(profiler::trace_json("test"));
  std::map<int, std::vector<json>> by_thread;
  int omp_spans = 0;
  for (const json& e : trace.at("traceEvents")) {
    if (e.at("ph") != "X") continue;
    CHECK(e.at("ts").get<double>() >= 0);
    CHECK(e.at("dur").get<double>() >= 0);
    by_thread[e.at("tid").get<int>()].push_back(e);
    if (e.at("cat") == "omp") ++omp_spans;
  }
  CHECK(omp_spans >= 1);  // conv3d.gather at least, one per thread that took part
  bool scale_inside_mean_bwd = false;
  for (auto& [tid, spans] : by_thread) {
    std::sort(spans.begin(), spans.end(), [](const json& a, const json& b) {
      const double ta = a["ts"], tb = b["ts"];
      return ta != tb ? ta < tb : a["dur"].get<double>() > b["dur"].get<double>();  // parent first
    });
    std::vector<const json*> open;  // the spans enclosing the current one
    for (const json& e : spans) {
      const double t0 = e["ts"];
      while (!open.empty() && (*open.back())["ts"].get<double>() + (*open.back())["dur"].get<double>() <= t0) open.pop_back();
      if (!open.empty()) {
        const double parent_end = (*open.back())["ts"].get<double>() + (*open.back())["dur"].get<double>();
        INFO(e.dump() << " inside " << open.back()->dump());
        CHECK(t0 + e["dur"].get<double>() <= parent_end + 1e-3);  // µs printed to the ns
        if (e["name"] == "scale" && (*open.back())["name"] == "mean" && (*open.back())["args"]["phase"] == "bwd")
          scale_inside_mean_bwd = true;
      }
      open.push_back(&e);
    }
  }
  CHECK(scale_inside_mean_bwd);
}

TEST_CASE("profiler: nothing is logged while it is off") {
  profiler::start();
  profiler::stop();
  REQUIRE_FALSE(profiler::on());
  tiny_step();
  CHECK(profiler::report().rows.empty());
  const json trace = json::parse(profiler::trace_json("off"));
  for (const json& e : trace.at("traceEvents")) CHECK(e.at("ph") == "M");  // metadata only
}

TEST_CASE("profiler: output paths are checked and both files are written") {
  const TempDir d;
  CHECK_THROWS_WITH(profiler::check_output_path("GENUDC_PROFILE", d.file("no/such/p.json")),
                    Catch::Contains("GENUDC_PROFILE=") && Catch::Contains("does not exist"));
  CHECK_THROWS_WITH(profiler::check_output_path("GENUDC_PROFILE", d.file("p.txt")), Catch::Contains("end in .json"));
  std::filesystem::create_directories(d.file("dir.json"));
  CHECK_THROWS_WITH(profiler::check_output_path("--profile", d.file("dir.json")), Catch::Contains("is a folder"));
  CHECK(profiler::table_path("a/p.json") == "a/p.txt");

  profiler::start();
  tiny_step();
  profiler::write_outputs(d.file("p.json"), "test");
  CHECK(json::parse(read_text(d.file("p.json"))).at("traceEvents").size() > 10);
  CHECK(read_text(d.file("p.txt")).find("conv3d") != std::string::npos);
}

TEST_CASE("profiler: GENUDC_PROFILE on the command line, and a clear error when it cannot be written") {
  const TempDir d;
  const std::string bin = GENUDC_BINARY;
  const std::string ok = "GENUDC_PROFILE='" + d.file("v.json") + "' '" + bin + "' version >/dev/null 2>'" +
                         d.file("err.txt") + "'";
  REQUIRE(std::system(ok.c_str()) == 0);
  CHECK(json::parse(read_text(d.file("v.json"))).contains("traceEvents"));
  CHECK(read_text(d.file("v.txt")).find("genudc profile: genudc version") != std::string::npos);
  const std::string bad =
      "GENUDC_PROFILE=/nonexistent/v.json '" + bin + "' version >/dev/null 2>'" + d.file("err.txt") + "'";
  CHECK(std::system(bad.c_str()) != 0);
  const std::string err = read_text(d.file("err.txt"));
  CHECK(err.find("GENUDC_PROFILE=/nonexistent/v.json: folder /nonexistent does not exist") != std::string::npos);
  CHECK(std::count(err.begin(), err.end(), '\n') == 1);
}
