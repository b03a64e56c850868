#include "loss_plot.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>

#include "udc/png.h"
#include "udc/text.h"

namespace genudc {

namespace {

constexpr int kScale = 2;  // text scale: 10 x 14 pixel glyphs

// The largest of 1, 2, 5 x 10^k that gives at least `want` intervals over `range`.
double nice_step(double range, int want) {
  const double raw = range / std::max(1, want), p = std::pow(10.0, std::floor(std::log10(raw)));
  for (double m : {5.0, 2.0, 1.0})
    if (m * p <= raw) return m * p;
  return p;
}

// A tick value with as many decimals as the step needs ("0.25", "1500", "2E-05" for tiny values).
std::string tick_label(double v, double step) {
  char buf[32];
  if (v != 0 && (std::fabs(v) < 1e-3 || std::fabs(v) >= 1e6)) {
    std::snprintf(buf, sizeof buf, "%.0E", v);
  } else {
    const int decimals = std::max(0, -int(std::floor(std::log10(step) + 1e-9)));
    std::snprintf(buf, sizeof buf, "%.*f", decimals, v);
  }
  return buf;
}

}  // namespace

LossPlotLabels stage_loss_labels(const std::string& stage) {
  LossPlotLabels l;
  if (stage == "vae") {
    l.title = "VAE: MSE of 2F-1 + KL weight x KL";
    l.y_label = "loss (F in -1/+1)";
  } else if (stage == "diffusion") {
    l.title = "latent diffusion: L1 of predicted noise";
    l.y_label = "loss (unit-variance noise)";
  } else if (stage == "refiner") {
    l.title = "vertex refiner: MSE of 2V-1 on vertex cubes";
    l.y_label = "loss (cells/2)^2";
  } else {
    l.title = stage + " loss";
  }
  return l;
}

void write_loss_plot(const std::string& png_path, const std::vector<float>& losses, const LossPlotLabels& labels,
                     int width, int height) {
  RgbImage img(width, height);
  const uint8_t ink[3] = {0, 0, 0}, grid[3] = {225, 225, 225}, raw[3] = {175, 175, 175}, avg[3] = {20, 80, 200};
  const int th = text_height(kScale);
  const int left = 12 + th + 8 * 6 * kScale, right = width - 16, top = 16 + 2 * th + 8, bottom = height - 2 * th - 24;

  std::vector<std::pair<int, double>> pts;  // (step index, loss)
  for (size_t i = 0; i < losses.size(); ++i)
    if (std::isfinite(losses[i]) && losses[i] > 0) pts.push_back({int(i), double(losses[i])});
  // Moving average over ~2 % of the steps (at least 1), of log10 loss.
  const size_t win = std::max<size_t>(1, pts.size() / 50);
  std::vector<double> mean(pts.size());
  double acc = 0;
  for (size_t k = 0; k < pts.size(); ++k) {
    acc += std::log10(pts[k].second);
    if (k >= win) acc -= std::log10(pts[k - win].second);
    mean[k] = std::pow(10.0, acc / double(std::min(k + 1, win)));
  }
  double lo = 1, hi = 10;
  if (!pts.empty()) {
    lo = hi = pts[0].second;
    for (const auto& p : pts) lo = std::min(lo, p.second), hi = std::max(hi, p.second);
  }
  const double mlo = mean.empty() ? lo : *std::min_element(mean.begin(), mean.end());
  const double mhi = mean.empty() ? hi : *std::max_element(mean.begin(), mean.end());
  const bool log_y = mhi > 10 * mlo;
  // y in axis space: log10 or linear.
  auto ax = [&](double v) { return log_y ? std::log10(v) : v; };
  double ylo, yhi;
  if (log_y) {
    ylo = std::floor(std::log10(lo));
    yhi = std::ceil(std::log10(hi));
  } else {
    const double step = nice_step(std::max(hi - lo, 1e-12 * hi), 5);
    ylo = std::floor(lo / step) * step;
    yhi = std::max(std::ceil(hi / step) * step, ylo + step);
  }
  const int n = std::max<int>(2, int(losses.size()));
  auto X = [&](double i) { return left + int(std::lround((right - left) * i / (n - 1))); };
  auto Y = [&](double v) { return bottom - int(std::lround((bottom - top) * (ax(v) - ylo) / (yhi - ylo))); };

  // y ticks: 1, 2, 5 per decade (log) or the nice step (linear), with grid lines.
  std::vector<double> yt;
  if (log_y) {
    for (double d = ylo; d <= yhi + 1e-9; d += 1)
      for (double m : {1.0, 2.0, 5.0})
        if (d + std::log10(m) <= yhi + 1e-9) yt.push_back(m * std::pow(10.0, d));
  } else {
    const double step = nice_step(yhi - ylo, 5);
    for (double v = ylo; v <= yhi + 1e-9 * step; v += step) yt.push_back(v);
  }
  for (double v : yt) {
    const int y = Y(v);
    img.line(left, y, right, y, grid);
    img.line(left - 6, y, left, y, ink);
    const double step = log_y ? v : nice_step(yhi - ylo, 5);
    const std::string s = tick_label(v, step);
    draw_text(img, left - 10 - text_width(s, kScale), y - th / 2, s, ink, kScale);
  }
  // x ticks: steps 1..losses.size().
  const double xstep = std::max(1.0, nice_step(double(n), 6));
  for (double s = 0; s <= n + 1e-9; s += xstep) {
    const int x = X(std::max(0.0, s - 1));
    img.line(x, bottom, x, bottom + 6, ink);
    const std::string t = tick_label(s, xstep);
    draw_text(img, x - text_width(t, kScale) / 2, bottom + 10, t, ink, kScale);
  }
  for (size_t k = 1; k < pts.size(); ++k)
    img.line(X(pts[k - 1].first), Y(pts[k - 1].second), X(pts[k].first), Y(pts[k].second), raw);
  for (size_t k = 1; k < pts.size(); ++k) {
    const int x0 = X(pts[k - 1].first), y0 = Y(mean[k - 1]), x1 = X(pts[k].first), y1 = Y(mean[k]);
    img.line(x0, y0, x1, y1, avg);
    img.line(x0, y0 + 1, x1, y1 + 1, avg);
  }
  img.line(left, top, left, bottom, ink);
  img.line(left, bottom, right, bottom, ink);
  draw_text(img, left, 12, labels.title, ink, kScale);
  const std::string legend = "GREY EACH STEP, BLUE MEAN OF " + std::to_string(win) + (log_y ? ", LOG SCALE" : "");
  draw_text(img, left, 12 + th + 6, legend, avg, 1 + kScale / 2);
  draw_text(img, (left + right - text_width(labels.x_label, kScale)) / 2, height - th - 8, labels.x_label, ink, kScale);
  draw_text_vertical(img, 8, (top + bottom + text_width(labels.y_label, kScale)) / 2, labels.y_label, ink, kScale);
  write_png(png_path, width, height, 3, img.rgb.data());
}

}  // namespace genudc
