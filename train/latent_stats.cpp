#include "train/latent_stats.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

#include "train/loss_log.h"

namespace genudc {

LatentStats LatentStats::of(const Tensor& z, const std::string& mode) {
  if (mode != "minmax" && mode != "std") throw std::invalid_argument("latent normalisation must be minmax or std, got '" + mode + "'");
  const int64_t N = z.size(0), C = z.size(1), per = z.numel() / (N * C);
  LatentStats s;
  s.mode = mode;
  const float* p = z.data();
  std::vector<double> sum(size_t(C), 0.0), sum2(size_t(C), 0.0);
  s.min.assign(size_t(C), std::numeric_limits<float>::max());
  s.max.assign(size_t(C), std::numeric_limits<float>::lowest());
  for (int64_t n = 0; n < N; ++n)
    for (int64_t c = 0; c < C; ++c)
      for (int64_t i = 0; i < per; ++i) {
        const float v = p[(n * C + c) * per + i];
        s.min[size_t(c)] = std::min(s.min[size_t(c)], v);
        s.max[size_t(c)] = std::max(s.max[size_t(c)], v);
        sum[size_t(c)] += v;
        sum2[size_t(c)] += double(v) * v;
      }
  if (mode == "minmax") return s;
  const double cnt = double(N * per);
  s.bound = 0;
  for (int64_t c = 0; c < C; ++c) {
    const double m = sum[size_t(c)] / cnt, var = std::max(0.0, sum2[size_t(c)] / cnt - m * m);
    s.mean.push_back(float(m));
    s.std.push_back(float(std::sqrt(var) > 1e-8 ? std::sqrt(var) : 1.0));
    s.bound = std::max({s.bound, (s.max[size_t(c)] - s.mean.back()) / s.std.back(), (s.mean.back() - s.min[size_t(c)]) / s.std.back()});
  }
  s.min.clear();
  s.max.clear();
  return s;
}

namespace {
// Applies z = a_c * z + b_c per channel.
void affine_channels(Tensor& z, const std::vector<float>& a, const std::vector<float>& b) {
  const int64_t N = z.size(0), C = z.size(1), per = z.numel() / (N * C);
  if (int64_t(a.size()) != C) throw std::invalid_argument("latent statistics for " + std::to_string(a.size()) +
                                                          " channels, latents have " + std::to_string(C));
  float* p = z.data();
  for (int64_t n = 0; n < N; ++n)
    for (int64_t c = 0; c < C; ++c)
      for (int64_t i = 0; i < per; ++i) p[(n * C + c) * per + i] = a[size_t(c)] * p[(n * C + c) * per + i] + b[size_t(c)];
}
float span(float lo, float hi) { return hi - lo > 1e-8f ? hi - lo : 1.0f; }
std::string floats(const std::vector<float>& v) {
  std::string s;
  for (size_t c = 0; c < v.size(); ++c) s += (c ? "," : "") + round_trip(v[c]);
  return s;
}
std::vector<float> parse_floats(const std::string& s) {
  std::vector<float> out;
  for (const std::string& v : split_fields(s, ',')) out.push_back(parse_float_field(v, "latent statistics"));
  return out;
}
}  // namespace

void LatentStats::normalize(Tensor& z) const {
  const size_t C = mode == "std" ? mean.size() : min.size();
  std::vector<float> a(C), b(C);
  for (size_t c = 0; c < C; ++c) {
    if (mode == "std") {
      a[c] = 1.0f / std[c];
      b[c] = -mean[c] / std[c];
    } else {
      a[c] = 2.0f / span(min[c], max[c]);
      b[c] = -1.0f - a[c] * min[c];
    }
  }
  affine_channels(z, a, b);
}

void LatentStats::denormalize(Tensor& z) const {
  const size_t C = mode == "std" ? mean.size() : min.size();
  std::vector<float> a(C), b(C);
  for (size_t c = 0; c < C; ++c) {
    if (mode == "std") {
      a[c] = std[c];
      b[c] = mean[c];
    } else {
      a[c] = 0.5f * span(min[c], max[c]);
      b[c] = min[c] + a[c];
    }
  }
  affine_channels(z, a, b);
}

std::string LatentStats::to_string() const {
  if (mode == "std") return "std;" + floats(mean) + ";" + floats(std) + ";" + round_trip(bound);
  return floats(min) + ";" + floats(max);
}

LatentStats LatentStats::from_string(const std::string& s) {
  const std::vector<std::string> parts = split_fields(s, ';');
  LatentStats out;
  if (!parts.empty() && parts[0] == "std") {
    if (parts.size() != 4) throw std::invalid_argument("latent statistics: expected 'std;mean,...;std,...;bound'");
    out.mode = "std";
    out.mean = parse_floats(parts[1]);
    out.std = parse_floats(parts[2]);
    out.bound = parse_float_field(parts[3], "latent statistics");
    if (out.mean.size() != out.std.size() || out.mean.empty())
      throw std::invalid_argument("latent statistics: mean and std counts differ");
    for (size_t c = 0; c < out.mean.size(); ++c)
      if (!std::isfinite(out.mean[c]) || !(out.std[c] > 0) || !std::isfinite(out.std[c]))
        throw std::invalid_argument("latent statistics: channel " + std::to_string(c) + " has a bad mean or std");
    if (!(out.bound > 0) || !std::isfinite(out.bound)) throw std::invalid_argument("latent statistics: bad bound");
    return out;
  }
  if (parts.size() != 2) throw std::invalid_argument("latent statistics: expected 'min,...;max,...'");
  out.min = parse_floats(parts[0]);
  out.max = parse_floats(parts[1]);
  if (out.min.size() != out.max.size() || out.min.empty())
    throw std::invalid_argument("latent statistics: min and max counts differ");
  for (size_t c = 0; c < out.min.size(); ++c)
    if (!std::isfinite(out.min[c]) || !std::isfinite(out.max[c]) || out.min[c] > out.max[c])
      throw std::invalid_argument("latent statistics: channel " + std::to_string(c) + " has min > max or NaN");
  return out;
}

}  // namespace genudc
