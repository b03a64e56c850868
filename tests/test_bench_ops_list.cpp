// `genudc bench ops --list`: the case selection bench/torch_compare.py relies on to run the cases one
// process each (--only a part of names, --only --exact one whole name), without measuring anything.
#include <catch2/catch.hpp>
#include <cstdlib>
#include <fstream>
#include <sstream>
#include <string>

#include "udc_test_util.h"

using udc_test::TempDir;

namespace {

// Runs `genudc bench ops --list ARGS`; returns its exit status and leaves stdout in `out`.
int list_cases(const std::string& args, std::string& out) {
  const TempDir d;
  const std::string cmd = std::string("'") + GENUDC_BINARY + "' bench ops --threads 1 --list " + args + " >'" +
                          d.file("out.txt") + "' 2>/dev/null";
  const int status = std::system(cmd.c_str());
  std::stringstream ss;
  ss << std::ifstream(d.file("out.txt")).rdbuf();
  out = ss.str();
  return status;
}

}  // namespace

TEST_CASE("bench ops --list: --only selects by a part of the name, --exact by the whole name") {
  std::string out;
  REQUIRE(list_cases("--only 'conv3d_64-64_16^3'", out) == 0);
  CHECK(out == "conv3d_64-64_16^3\nupsample_conv3d_64-64_16^3\nconv3d_64-64_16^3_n16\n");
  REQUIRE(list_cases("--only 'conv3d_64-64_16^3' --exact", out) == 0);
  CHECK(out == "conv3d_64-64_16^3\n");
  CHECK(list_cases("--only 'conv3d_64-64_16' --exact", out) != 0);  // no case has that whole name
}
