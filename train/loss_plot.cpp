#include "loss_plot.h"

#include <algorithm>
#include <cmath>
#include <cstdint>

#include "udc/png.h"

namespace genudc {

namespace {

struct Canvas {
  int w, h;
  std::vector<uint8_t> rgb;
  Canvas(int w_, int h_) : w(w_), h(h_), rgb(size_t(w_) * size_t(h_) * 3, 255) {}
  void set(int x, int y, const uint8_t c[3]) {
    if (x < 0 || y < 0 || x >= w || y >= h) return;
    for (int k = 0; k < 3; ++k) rgb[(size_t(y) * size_t(w) + size_t(x)) * 3 + size_t(k)] = c[k];
  }
  // Bresenham line.
  void line(int x0, int y0, int x1, int y1, const uint8_t c[3]) {
    const int dx = std::abs(x1 - x0), dy = -std::abs(y1 - y0), sx = x0 < x1 ? 1 : -1, sy = y0 < y1 ? 1 : -1;
    int err = dx + dy;
    for (;;) {
      set(x0, y0, c);
      if (x0 == x1 && y0 == y1) return;
      const int e2 = 2 * err;
      if (e2 >= dy) {
        err += dy;
        x0 += sx;
      }
      if (e2 <= dx) {
        err += dx;
        y0 += sy;
      }
    }
  }
};

}  // namespace

void write_loss_plot(const std::string& png_path, const std::vector<float>& losses, int width, int height) {
  Canvas cv(width, height);
  const int left = 40, right = width - 10, top = 10, bottom = height - 30;
  const uint8_t axis[3] = {0, 0, 0}, grid[3] = {220, 220, 220}, raw[3] = {170, 170, 170}, avg[3] = {20, 80, 200};
  std::vector<std::pair<int, double>> pts;  // (step index, log10 loss)
  for (size_t i = 0; i < losses.size(); ++i)
    if (std::isfinite(losses[i]) && losses[i] > 0) pts.push_back({int(i), std::log10(double(losses[i]))});
  double lo = 0, hi = 1;
  if (!pts.empty()) {
    lo = hi = pts[0].second;
    for (const auto& p : pts) lo = std::min(lo, p.second), hi = std::max(hi, p.second);
    lo = std::floor(lo);
    hi = std::max(std::ceil(hi), lo + 1);
  }
  const int n = std::max<int>(2, int(losses.size()));
  auto X = [&](double i) { return left + int(std::lround((right - left) * i / (n - 1))); };
  auto Y = [&](double v) { return bottom - int(std::lround((bottom - top) * (v - lo) / (hi - lo))); };
  for (double d = lo; d <= hi + 1e-9; d += 1) cv.line(left, Y(d), right, Y(d), grid);  // decades
  for (size_t k = 1; k < pts.size(); ++k)
    cv.line(X(pts[k - 1].first), Y(pts[k - 1].second), X(pts[k].first), Y(pts[k].second), raw);
  // Moving average over a window of ~2% of the steps (at least 1).
  const size_t win = std::max<size_t>(1, pts.size() / 50);
  double acc = 0;
  int px = -1, py = -1;
  for (size_t k = 0; k < pts.size(); ++k) {
    acc += pts[k].second;
    if (k >= win) acc -= pts[k - win].second;
    const double m = acc / double(std::min(k + 1, win));
    const int x = X(pts[k].first), y = Y(m);
    if (px >= 0) {
      cv.line(px, py, x, y, avg);
      cv.line(px, py + 1, x, y + 1, avg);
    }
    px = x;
    py = y;
  }
  cv.line(left, top, left, bottom, axis);
  cv.line(left, bottom, right, bottom, axis);
  for (double d = lo; d <= hi + 1e-9; d += 1) cv.line(left - 5, Y(d), left, Y(d), axis);  // ticks per decade
  write_png(png_path, width, height, 3, cv.rgb.data());
}

}  // namespace genudc
