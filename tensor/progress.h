// A progress bar on stderr: "label [#####.....] 41/100  12.3 it/s  ETA 0:05  <status>".
// On a terminal it redraws in place at most 10 times a second. Elsewhere (logs, CI) every draw is
// a line of its own, so it prints one line each time another ~10 % of the total is done or 30 s
// have passed since the last line, whichever comes first, and the final line: at most 10 lines for
// a job shorter than 30 s (at 10 %, ..., 90 % and the final one), however many ticks.
// Thread-safe: tick() may be called from OpenMP workers.
#pragma once
#include <chrono>
#include <cstdint>
#include <cstdio>
#include <mutex>
#include <string>

namespace genudc {

class Progress {
 public:
  // `out` is where the bar goes (stderr; tests pass a file); terminal or not is isatty(fileno(out)).
  // Under MPI only rank 0 shows its bar (tensor/distributed.h).
  Progress(std::string label, int64_t total, bool enabled = true, std::FILE* out = stderr);
  ~Progress();  // finishes the bar
  void tick(int64_t n = 1);
  void set_status(const std::string& status);  // short text after the ETA (e.g. "loss 0.0213")
  void finish();

 private:
  void draw(bool final_line);
  std::string label_, status_;
  int64_t total_, done_ = 0;
  int64_t next_line_at_;  // off a terminal: done_ at which the next ~10 % line is due
  std::FILE* out_;
  bool enabled_, tty_, finished_ = false;
  std::chrono::steady_clock::time_point start_, last_draw_;
  std::mutex mu_;
};

}  // namespace genudc
