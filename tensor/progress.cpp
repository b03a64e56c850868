#include "progress.h"

#include <unistd.h>

#include <algorithm>
#include <cstdio>

#include "tensor/distributed.h"

namespace genudc {

using Clock = std::chrono::steady_clock;

// Off a terminal: one line per tenth of the total (rounded up, at least one tick).
static int64_t tenth(int64_t total) { return std::max<int64_t>(1, (total + 9) / 10); }

Progress::Progress(std::string label, int64_t total, bool enabled, std::FILE* out)
    : label_(std::move(label)),
      total_(total),
      next_line_at_(tenth(total)),
      out_(out),
      enabled_(enabled && dist::is_root()),  // one bar per job: rank 0's
      tty_(isatty(fileno(out))) {
  start_ = last_draw_ = Clock::now();
}

Progress::~Progress() { finish(); }

void Progress::tick(int64_t n) {
  std::lock_guard<std::mutex> lock(mu_);
  done_ += n;
  const auto now = Clock::now();
  const double since = std::chrono::duration<double>(now - last_draw_).count();
  if (tty_) {
    if (since >= 0.1) {
      last_draw_ = now;
      draw(false);
    }
    return;
  }
  if (done_ >= total_) return;  // the final line comes from finish()
  if (done_ >= next_line_at_ || since >= 30.0) {
    last_draw_ = now;
    next_line_at_ = (done_ / tenth(total_) + 1) * tenth(total_);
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
  std::fprintf(out_, "%s%s [%s] %lld/%lld  %.3g it/s  %s  %s%s", tty_ ? "\r" : "", label_.c_str(), bar.c_str(),
               static_cast<long long>(done_), static_cast<long long>(total_), rate, eta.c_str(), status_.c_str(),
               (tty_ && !final_line) ? "\x1b[K" : "\n");
  std::fflush(out_);
}

}  // namespace genudc
