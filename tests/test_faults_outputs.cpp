// Fault injection through the real `genudc` binary, continued (test_faults.cpp has the file-size
// limit, read-only folders and SIGKILL during fit and training): SIGKILL during `extract`, two
// processes writing one output folder, a stdout that cannot be written (/dev/full, a closed pipe),
// and warnings / listings that quote file names or bytes (escaped: one line, no control character).
#include <catch2/catch.hpp>

#include <filesystem>
#include <random>

#include "genudc_run.h"
#include "tensor/fileio.h"
#include "tensor/safetensors.h"
#include "udc/batch.h"
#include "udc/mesh_io.h"
#include "udc/udc_file.h"
#include "udc_test_util.h"

using namespace genudc;
using namespace genudc_run;
using udc_test::TempDir;
namespace fs = std::filesystem;

namespace {

// True once `dir` holds a hidden file (the temporary of an atomic write in progress).
bool has_hidden_file(const fs::path& dir) {
  std::error_code ec;
  for (const auto& e : fs::directory_iterator(dir, ec))
    if (e.path().filename().string()[0] == '.') return true;
  return false;
}

// No control character other than the newline ending each line.
bool has_control_character(const std::string& s) {
  for (const char ch : s) {
    const unsigned char c = static_cast<unsigned char>(ch);
    if ((c < 0x20 && c != '\n') || c == 0x7f) return true;
  }
  return false;
}

RunOptions stdout_to(const std::string& where) {
  RunOptions o;
  o.stdout_to = where;
  return o;
}

}  // namespace

TEST_CASE("faults: SIGKILL during extract leaves the old mesh or none, never a partial one, and a rerun works", "[faults]") {
  TempDir d;
  const std::string mesh = d.write("tet.obj", tetra_obj());
  REQUIRE(run_genudc({"fit", mesh, "-o", d.file("grids"), "-r", "64", "-q"}).exit_code == 0);
  const std::string grid = d.file("grids/tet.udc");
  std::mt19937 gen(3);
  for (const char* ext : {"obj", "ply"}) {
    const std::string dir = d.file(std::string("out_") + ext), out = dir + "/tet." + ext;
    fs::create_directory(dir);
    REQUIRE(run_genudc({"extract", grid, "-o", out}).exit_code == 0);
    const std::vector<uint8_t> whole = read_file_bytes(out);  // extraction is deterministic
    int kills = 0;
    for (int round = 0; round < 6; ++round) {
      if (round % 3 == 0) fs::remove(out);  // a first write too, not only a rewrite
      const bool had = fs::exists(out);
      RunOptions o;
      const auto t0 = std::chrono::steady_clock::now();
      if (round % 2 == 0) {  // at the moment the temporary appears, or a little later
        o.kill_when = [&] { return has_hidden_file(dir); };
        o.kill_after_ms = std::uniform_real_distribution<double>(0, 3)(gen);
      } else {  // anywhere in the run
        o.kill_when = [&] { return std::chrono::steady_clock::now() - t0 > std::chrono::milliseconds(5); };
        o.kill_after_ms = std::uniform_real_distribution<double>(0, 600)(gen);
      }
      const Run r = run_genudc({"extract", grid, "-o", out}, o);
      kills += r.killed;
      INFO("round " << round << (r.killed ? " killed" : " finished"));
      require_no_visible_temporary(dir);
      if (r.killed && !had) REQUIRE((!fs::exists(out) || read_file_bytes(out) == whole));
      if (fs::exists(out)) REQUIRE(read_file_bytes(out) == whole);
      REQUIRE(collect_mesh_inputs({dir}).size() == fs::exists(out));  // a leftover is never an input
    }
    REQUIRE(kills > 0);
    const Run again = run_genudc({"extract", grid, "-o", out});
    INFO(again.err);
    REQUIRE(again.exit_code == 0);
    REQUIRE(read_file_bytes(out) == whole);
    REQUIRE(read_mesh(out).faces.size() > 1000);
  }
}

TEST_CASE("faults: two processes writing one output folder both finish with every output whole", "[faults]") {
  TempDir d;
  fs::create_directories(d.file("a"));
  fs::create_directories(d.file("b"));
  for (int i = 0; i < 4; ++i) {
    d.write("a/m" + std::to_string(i) + ".obj", tetra_obj());      // the same names from both ...
    d.write("b/m" + std::to_string(i) + ".obj", tetra_obj());
    d.write("b/n" + std::to_string(i) + ".obj", tetra_obj());      // ... and names only one writes
  }
  const std::string out = d.file("out");
  const Child first = start_genudc({"fit", d.file("a"), "-o", out, "-r", "40", "-q"});
  const Child second = start_genudc({"fit", d.file("b"), "-o", out, "-r", "40", "-q"});
  const Run r1 = wait_genudc(first), r2 = wait_genudc(second);
  INFO(r1.err << r2.err);
  REQUIRE(r1.exit_code == 0);
  REQUIRE(r2.exit_code == 0);
  std::vector<std::string> expected;
  for (const char* stem : {"m", "n"})
    for (int i = 0; i < 4; ++i) expected.push_back(stem + std::to_string(i) + ".udc");
  REQUIRE(listing(out) == expected);  // no temporary left at all: both writers finished
  for (const std::string& name : expected) REQUIRE(load_udc((fs::path(out) / name).string()).X == 40);
}

TEST_CASE("faults: a stdout that cannot be written is one error line and exit 1, the files still whole", "[faults]") {
  TempDir d;
  const std::string mesh = d.write("tet.obj", tetra_obj());
  const std::vector<std::pair<std::string, std::string>> cases{{"/dev/full", "No space left on device"},
                                                               {kClosedPipe, "Broken pipe"}};
  for (const auto& [where, why] : cases) {
    INFO(where);
    for (const std::vector<std::string>& args : std::vector<std::vector<std::string>>{{"version"}, {"info", mesh}}) {
      const Run r = run_genudc(args, stdout_to(where));
      INFO(r.err);
      REQUIRE(r.exit_code == 1);
      REQUIRE(lines(r.err) == 1);
      REQUIRE_THAT(r.err, Catch::StartsWith("genudc " + args[0] + ": error: cannot write to standard output: " + why));
    }
    // a command that writes files: they are written (atomically) before the report fails
    const std::string out = d.file("out.obj");
    REQUIRE(run_genudc({"fit", mesh, "-o", d.file("grids"), "-r", "16", "-q"}).exit_code == 0);
    const Run ex = run_genudc({"extract", d.file("grids/tet.udc"), "-o", out}, stdout_to(where));
    REQUIRE(ex.exit_code == 1);
    REQUIRE_THAT(ex.err, Catch::Contains("standard output"));
    REQUIRE(read_mesh(out).faces.size() > 10);
    fs::remove(out);
  }
  // and a stdout that works is no error
  const Run ok = run_genudc({"info", mesh}, stdout_to(d.file("info.txt")));
  REQUIRE(ok.exit_code == 0);
  REQUIRE_THAT(read_file_text(d.file("info.txt")), Catch::Contains("4 vertices (0 used by no face), 4 triangles"));
}

TEST_CASE("faults: warnings and listings quoting file names or bytes are escaped, one line each", "[faults][hostile]") {
  TempDir d;
  const std::string evil = "a\nb\x1b[2Jc\x7f";  // a newline, a terminal escape, DEL
  const std::string escaped = "a\\x0ab\\x1b[2Jc\\x7f";
  // the stale-temporary warning of a folder scan, for a temporary named with control characters
  fs::create_directory(d.file("in"));
  d.write("in/tet.obj", tetra_obj());
  d.write("in/." + evil + ".obj.tmp-123-0123abcd", "half");
  const Run fit = run_genudc({"fit", d.file("in"), "-o", d.file("grids"), "-r", "8", "-q"});
  INFO(fit.err);
  REQUIRE(fit.exit_code == 0);
  REQUIRE(lines(fit.err) == 1);
  REQUIRE_THAT(fit.err, Catch::Contains("warning: ") && Catch::Contains(escaped) && Catch::Contains("stale temporary"));
  REQUIRE(!has_control_character(fit.err));

  // eval's note on shapes there as a mesh and as a .udc, in a folder whose name has control characters
  const std::string set = d.file("set" + evil);
  fs::create_directory(set);
  d.write("set" + evil + "/tet.obj", tetra_obj());
  fs::copy_file(d.file("grids/tet.udc"), set + "/tet.udc");
  const Run ev = run_genudc({"eval", "--gen", set, "--ref", d.file("in"), "--metrics", "cd", "--points", "64"});
  INFO(ev.err);
  REQUIRE(ev.exit_code == 0);
  REQUIRE_THAT(ev.err, Catch::Contains("set" + escaped) && Catch::Contains("using the meshes"));
  REQUIRE(!has_control_character(ev.err));

  // `genudc info` lists bytes of the file: the grid's source name, safetensors metadata
  UdcGrid g = load_udc(d.file("grids/tet.udc"));
  g.source = evil;
  save_udc(d.file("evil.udc"), g);
  SafeTensors st;
  st.metadata[evil] = evil;
  const float w[2] = {1, 2};
  st.add("w" + evil, DType::F32, {2}, w);
  save_safetensors(d.file("evil.safetensors"), st);
  for (const std::string& file : {d.file("evil.udc"), d.file("evil.safetensors")}) {
    const Run info = run_genudc({"info", file}, stdout_to(d.file("info.txt")));
    INFO(info.err);
    REQUIRE(info.exit_code == 0);
    const std::string text = read_file_text(d.file("info.txt"));
    INFO(text);
    REQUIRE_THAT(text, Catch::Contains(escaped));
    REQUIRE(!has_control_character(text));
    REQUIRE(text.find("\nb") == std::string::npos);  // the quoted newline did not start a line
  }
}

TEST_CASE("info --compare: the same tensors exit 0 whatever the metadata, a changed one exits 1 naming it", "[faults][cli]") {
  TempDir d;
  const float w[3] = {1, 2, 3}, w2[3] = {1, 2, 3.5f}, b[1] = {7};
  auto write = [&](const std::string& name, const float* wv, const std::string& meta) {
    SafeTensors st;
    st.metadata["run_config"] = meta;
    st.add("w", DType::F32, {3}, wv);
    st.add("b", DType::F32, {1}, b);
    save_safetensors(d.file(name), st);
  };
  write("a.safetensors", w, "steps 5000");
  write("same.safetensors", w, "steps 12000");
  write("other.safetensors", w2, "steps 5000");
  const Run same = run_genudc({"info", d.file("a.safetensors"), "--compare", d.file("same.safetensors")},
                              stdout_to(d.file("same.txt")));
  INFO(same.err);
  REQUIRE(same.exit_code == 0);
  const std::string same_text = read_file_text(d.file("same.txt"));
  REQUIRE_THAT(same_text, Catch::Contains("2 tensors identical, 0 differ") && Catch::Contains("metadata differs: run_config"));
  const Run other = run_genudc({"info", d.file("a.safetensors"), "--compare", d.file("other.safetensors")},
                               stdout_to(d.file("other.txt")));
  REQUIRE(other.exit_code == 1);
  const std::string other_text = read_file_text(d.file("other.txt"));
  REQUIRE_THAT(other_text, Catch::Contains("1 tensors identical, 1 differ") && Catch::Contains("differs: w (1 of 12 bytes)"));
  REQUIRE(other_text.find("metadata differs") == std::string::npos);
}
