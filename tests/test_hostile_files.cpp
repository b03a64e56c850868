// Hostile files and faults: leftovers of killed writes in input folders.
#include <catch2/catch.hpp>
#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <unistd.h>

#include "eval/evaluate.h"
#include "tensor/fileio.h"
#include "train/dataset.h"
#include "udc/batch.h"
#include "udc/udc_file.h"
#include "udc_test_util.h"

using namespace genudc;
using udc_test::TempDir;

namespace {

// Runs `fn` with stderr sent to a file; returns what it printed there.
template <class Fn>
std::string stderr_of(Fn fn) {
  TempDir d;
  const std::string path = d.file("stderr.txt");
  std::fflush(stderr);
  const int saved = ::dup(2);
  FILE* f = std::fopen(path.c_str(), "w");
  ::dup2(::fileno(f), 2);
  std::fclose(f);
  try {
    fn();
  } catch (...) {
    std::fflush(stderr);
    ::dup2(saved, 2);
    ::close(saved);
    throw;
  }
  std::fflush(stderr);
  ::dup2(saved, 2);
  ::close(saved);
  return read_file_text(path);
}

size_t count_lines(const std::string& s) { return size_t(std::count(s.begin(), s.end(), '\n')); }

UdcGrid empty_grid(int X) {
  UdcGrid g;
  g.X = X;
  g.F.assign(g.cells() * 3, 0);
  g.V.assign(g.cells() * 3, 0.5f);
  return g;
}

const char* kTriangleObj = "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n";

}  // namespace

TEST_CASE("temporaries: names never match an input pattern, old and new ones are recognised", "[fileio][hostile]") {
  TempDir d;
  const std::string out = d.file("a.udc");
  save_udc(out, empty_grid(4));
  std::vector<std::string> names;
  for (const auto& e : std::filesystem::directory_iterator(d.path)) names.push_back(e.path().filename().string());
  REQUIRE(names == std::vector<std::string>{"a.udc"});  // no leftover after a successful write

  REQUIRE(is_temporary_file_name(".a.udc.tmp-123-0123abcd"));
  REQUIRE(is_temporary_file_name(".chair.v2.obj.tmp-7-ffffffff"));
  REQUIRE(is_temporary_file_name("a.tmp123.0123abcd.udc"));  // the older pattern, real extension kept
  REQUIRE(is_temporary_file_name("chair.v2.tmp9.deadbeef.obj"));
  REQUIRE(is_temporary_file_name("README.tmp42.00000000"));
  for (const char* name : {"a.udc", "a.tmp.udc", "tmp123.0123abcd", "a.tmp123.0123abc.udc", "a.tmp123.0123ABCD.udc",
                           "a.tmp123.0123abcd.udc.bak", ".hidden.udc", "a.udc.tmp-123-0123abcd", ".a.udc.tmp--0123abcd"}) {
    INFO(name);
    REQUIRE_FALSE(is_temporary_file_name(name));
  }
}

TEST_CASE("temporaries: folder scans skip stale temporaries of both patterns, one stderr line each", "[fileio][hostile]") {
  TempDir d;
  save_udc(d.file("good.udc"), empty_grid(4));
  d.write("good.tmp4242.0badf00d.udc", "half-written");  // older pattern: kept the extension
  d.write(".good.udc.tmp-4242-0badf00d", "half-written");
  std::vector<UdcGrid> loaded;
  const std::string err = stderr_of([&] { loaded = load_udc_folder(d.path.string()); });
  REQUIRE(loaded.size() == 1);
  REQUIRE(loaded[0].name == "good");
  REQUIRE(count_lines(err) == 2);
  REQUIRE_THAT(err, Catch::Contains("good.tmp4242.0badf00d.udc") && Catch::Contains(".good.udc.tmp-4242-0badf00d") &&
                        Catch::Contains("stale temporary"));

  TempDir m;
  const std::string good = m.write("good.obj", kTriangleObj);
  m.write("good.tmp99.12345678.obj", "v 0 0");
  m.write(".good.obj.tmp-99-12345678", "v 0 0");
  std::vector<std::string> eval_files, fit_files;
  const std::string err_eval = stderr_of([&] { eval_files = list_shape_files(m.path.string()); });
  const std::string err_fit = stderr_of([&] { fit_files = collect_mesh_inputs({m.path.string()}); });
  REQUIRE(eval_files == std::vector<std::string>{good});
  REQUIRE(fit_files == std::vector<std::string>{good});
  REQUIRE(count_lines(err_eval) == 2);
  REQUIRE(count_lines(err_fit) == 2);
}
