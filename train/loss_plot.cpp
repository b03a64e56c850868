#include "loss_plot.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <iterator>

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

namespace {

// One series' points (step index, loss > 0) and the moving average of log10 loss over ~2 % of its
// steps (at least 1).
struct Curve {
  std::vector<std::pair<int, double>> pts;
  std::vector<double> mean;
  size_t win = 1;
};

Curve curve_of(const std::vector<float>& losses) {
  Curve c;
  for (size_t i = 0; i < losses.size(); ++i)
    if (std::isfinite(losses[i]) && losses[i] > 0) c.pts.push_back({int(i), double(losses[i])});
  c.win = std::max<size_t>(1, c.pts.size() / 50);
  c.mean.resize(c.pts.size());
  double acc = 0;
  for (size_t k = 0; k < c.pts.size(); ++k) {
    acc += std::log10(c.pts[k].second);
    if (k >= c.win) acc -= std::log10(c.pts[k - c.win].second);
    c.mean[k] = std::pow(10.0, acc / double(std::min(k + 1, c.win)));
  }
  return c;
}

// Curve colours of a plot with several series, in order.
constexpr uint8_t kPalette[][3] = {{20, 80, 200}, {90, 170, 240}, {200, 40, 30}, {240, 140, 40}, {30, 150, 60}, {140, 60, 170}};

}  // namespace

void write_loss_plot(const std::string& png_path, const std::vector<float>& losses, const LossPlotLabels& labels,
                     int width, int height) {
  write_loss_plot(png_path, std::vector<LossSeries>{{"", losses}}, labels, width, height);
}

void write_loss_plot(const std::string& png_path, const std::vector<LossSeries>& series, const LossPlotLabels& labels,
                     int width, int height) {
  RgbImage img(width, height);
  const uint8_t ink[3] = {0, 0, 0}, grid[3] = {225, 225, 225}, raw[3] = {175, 175, 175};
  const int th = text_height(kScale);
  const int left = 12 + th + 8 * 6 * kScale, right = width - 16, top = 16 + 2 * th + 8, bottom = height - 2 * th - 24;
  const bool single = series.size() == 1;

  std::vector<Curve> curves;
  size_t steps = 0;
  for (const LossSeries& s : series) curves.push_back(curve_of(s.losses)), steps = std::max(steps, s.losses.size());
  // The axis range: every loss of a single series, the moving averages of several.
  double lo = 1, hi = 10, mlo = 0, mhi = 0;
  bool any = false;
  for (const Curve& c : curves)
    for (size_t k = 0; k < c.pts.size(); ++k) {
      const double v = single ? c.pts[k].second : c.mean[k];
      lo = any ? std::min(lo, v) : v, hi = any ? std::max(hi, v) : v;
      mlo = any ? std::min(mlo, c.mean[k]) : c.mean[k], mhi = any ? std::max(mhi, c.mean[k]) : c.mean[k];
      any = true;
    }
  if (!any) mlo = lo, mhi = hi;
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
  const int n = std::max<int>(2, int(steps));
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
  // x ticks: steps 1..steps.
  const double xstep = std::max(1.0, nice_step(double(n), 6));
  for (double s = 0; s <= n + 1e-9; s += xstep) {
    const int x = X(std::max(0.0, s - 1));
    img.line(x, bottom, x, bottom + 6, ink);
    const std::string t = tick_label(s, xstep);
    draw_text(img, x - text_width(t, kScale) / 2, bottom + 10, t, ink, kScale);
  }
  // Clipped to the plot: the y range of several series is that of their averages.
  auto Yc = [&](double v) { return std::clamp(Y(v), top, bottom); };
  if (single)
    for (size_t k = 1; k < curves[0].pts.size(); ++k) {
      const auto& p = curves[0].pts;
      img.line(X(p[k - 1].first), Y(p[k - 1].second), X(p[k].first), Y(p[k].second), raw);
    }
  for (size_t c = 0; c < curves.size(); ++c) {
    const uint8_t* col = kPalette[c % std::size(kPalette)];
    const Curve& cv = curves[c];
    for (size_t k = 1; k < cv.pts.size(); ++k) {
      const int x0 = X(cv.pts[k - 1].first), y0 = Yc(cv.mean[k - 1]), x1 = X(cv.pts[k].first), y1 = Yc(cv.mean[k]);
      img.line(x0, y0, x1, y1, col);
      img.line(x0, y0 + 1, x1, y1 + 1, col);
    }
  }
  img.line(left, top, left, bottom, ink);
  img.line(left, bottom, right, bottom, ink);
  draw_text(img, left, 12, labels.title, ink, kScale);
  const std::string scale = log_y ? ", LOG SCALE" : "";
  if (single) {
    const std::string legend = "GREY EACH STEP, BLUE MEAN OF " + std::to_string(curves[0].win) + scale;
    draw_text(img, left, 12 + th + 6, legend, kPalette[0], 1 + kScale / 2);
  } else {  // the names in their colours, then the window
    int x = left;
    for (size_t c = 0; c < series.size(); ++c) {
      draw_text(img, x, 12 + th + 6, series[c].name, kPalette[c % std::size(kPalette)], 1 + kScale / 2);
      x += text_width(series[c].name + "  ", 1 + kScale / 2);
    }
    draw_text(img, x, 12 + th + 6, "MEANS OF " + std::to_string(curves[0].win) + " STEPS" + scale, ink, 1 + kScale / 2);
  }
  draw_text(img, (left + right - text_width(labels.x_label, kScale)) / 2, height - th - 8, labels.x_label, ink, kScale);
  draw_text_vertical(img, 8, (top + bottom + text_width(labels.y_label, kScale)) / 2, labels.y_label, ink, kScale);
  write_png(png_path, width, height, 3, img.rgb.data());
}

}  // namespace genudc
