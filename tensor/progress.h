// A progress bar on stderr: "label [#####.....] 41/100  12.3 it/s  ETA 0:05  <status>".
// Redraws at most 10 times a second on a terminal; elsewhere (logs, CI) prints a line at most every
// 10 seconds and at the end. Thread-safe: tick() may be called from OpenMP workers.
#pragma once
#include <chrono>
#include <cstdint>
#include <mutex>
#include <string>

namespace genudc {

class Progress {
 public:
  Progress(std::string label, int64_t total, bool enabled = true);
  ~Progress();  // finishes the bar
  void tick(int64_t n = 1);
  void set_status(const std::string& status);  // short text after the ETA (e.g. "loss 0.0213")
  void finish();

 private:
  void draw(bool final_line);
  std::string label_, status_;
  int64_t total_, done_ = 0;
  bool enabled_, tty_, finished_ = false;
  std::chrono::steady_clock::time_point start_, last_draw_;
  std::mutex mu_;
};

}  // namespace genudc
