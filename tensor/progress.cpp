#include "progress.h"

#include <unistd.h>

#include <cstdio>

namespace genudc {

using Clock = std::chrono::steady_clock;

Progress::Progress(std::string label, int64_t total, bool enabled)
    : label_(std::move(label)), total_(total), enabled_(enabled), tty_(isatty(2)) {
  start_ = last_draw_ = Clock::now();
}

Progress::~Progress() { finish(); }

void Progress::tick(int64_t n) {
  std::lock_guard<std::mutex> lock(mu_);
  done_ += n;
  const auto now = Clock::now();
  const double since = std::chrono::duration<double>(now - last_draw_).count();
  if (since >= (tty_ ? 0.1 : 10.0)) {
    last_draw_ = now;
    draw(false);
  }
}

void Progress::set_status(const std::string& status) {
  std::lock_guard<std::mutex> lock(mu_);
  status_ = status;
}

void Progress::finish() {
  std::lock_guard<std::mutex> lock(mu_);
  if (finished_) return;
  finished_ = true;
  draw(true);
}

static std::string hms(double s) {
  if (!(s >= 0) || s > 1e7) return "--:--";
  const long t = long(s + 0.5);
  char buf[32];
  if (t >= 3600)
    std::snprintf(buf, sizeof buf, "%ld:%02ld:%02ld", t / 3600, (t / 60) % 60, t % 60);
  else
    std::snprintf(buf, sizeof buf, "%ld:%02ld", t / 60, t % 60);
  return buf;
}

void Progress::draw(bool final_line) {
  if (!enabled_) return;
  const double elapsed = std::chrono::duration<double>(Clock::now() - start_).count();
  const double rate = elapsed > 0 ? done_ / elapsed : 0.0;
  const double frac = total_ > 0 ? double(done_) / double(total_) : 1.0;
  constexpr int kWidth = 24;
  std::string bar(kWidth, '.');
  for (int i = 0; i < int(frac * kWidth + 1e-9) && i < kWidth; ++i) bar[i] = '#';
  const std::string eta = final_line ? hms(elapsed) : "ETA " + hms(rate > 0 ? (total_ - done_) / rate : -1);
  std::fprintf(stderr, "%s%s [%s] %lld/%lld  %.3g it/s  %s  %s%s", tty_ ? "\r" : "", label_.c_str(), bar.c_str(),
               static_cast<long long>(done_), static_cast<long long>(total_), rate, eta.c_str(), status_.c_str(),
               (tty_ && !final_line) ? "\x1b[K" : "\n");
  std::fflush(stderr);
}

}  // namespace genudc
