// tensor/progress.h off a terminal (a log file): a bounded number of lines however many ticks.
#include <catch2/catch.hpp>
#include <cstdio>
#include <string>
#include <vector>

#include "tensor/progress.h"

namespace {

// Runs `ticks` ticks of one Progress into a temporary file (never a terminal); returns its lines.
template <class TickAll>
std::vector<std::string> progress_lines(int64_t total, bool enabled, TickAll tick_all) {
  std::FILE* f = std::tmpfile();
  REQUIRE(f != nullptr);
  {
    genudc::Progress bar("test", total, enabled, f);
    tick_all(bar);
  }  // the destructor prints the final line
  std::rewind(f);
  std::vector<std::string> lines(1);
  for (int c; (c = std::fgetc(f)) != EOF;) {
    if (c == '\n')
      lines.emplace_back();
    else
      lines.back() += char(c);
  }
  std::fclose(f);
  REQUIRE(lines.back().empty());  // every line ends with '\n'
  lines.pop_back();
  return lines;
}

}  // namespace

TEST_CASE("progress: off a terminal, one line per ~10 % plus the final line", "[tensor][progress]") {
  const auto lines = progress_lines(1000, true, [](genudc::Progress& bar) {
    for (int i = 0; i < 1000; ++i) bar.tick();
  });
  // 100, 200, ..., 900 and the final 1000/1000; a line every 30 s could add one on a stalled machine.
  CHECK(lines.size() >= 10);
  CHECK(lines.size() <= 12);
  for (const auto& l : lines) CHECK(l.find('\r') == std::string::npos);  // no in-place redraws
  CHECK(lines.front().find("100/1000") != std::string::npos);
  CHECK(lines.back().find("[########################] 1000/1000") != std::string::npos);
}

TEST_CASE("progress: off a terminal, ticks from OpenMP workers and uneven steps stay bounded", "[tensor][progress]") {
  const auto omp = progress_lines(1000, true, [](genudc::Progress& bar) {
#pragma omp parallel for schedule(dynamic, 7)
    for (int i = 0; i < 1000; ++i) bar.tick();
  });
  CHECK(omp.size() >= 10);
  CHECK(omp.size() <= 12);
  CHECK(omp.back().find("1000/1000") != std::string::npos);

  const auto jumps = progress_lines(1000, true, [](genudc::Progress& bar) {
    bar.tick(450);  // past four tenths at once: one line
    bar.tick(550);  // reaches the total: the final line only
  });
  CHECK(jumps.size() == 2);

  const auto small = progress_lines(3, true, [](genudc::Progress& bar) {
    for (int i = 0; i < 3; ++i) bar.tick();
  });
  CHECK(small.size() == 3);  // 1/3, 2/3, final

  CHECK(progress_lines(0, true, [](genudc::Progress&) {}).size() == 1);
  CHECK(progress_lines(1000, false, [](genudc::Progress& bar) { bar.tick(1000); }).empty());
}
