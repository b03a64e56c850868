// Tensor::normal / normal_fill (tensor/kernels/normal.h): the distribution (moments, tails, a
// Kolmogorov-Smirnov test, the two Box-Muller outputs uncorrelated), the same bits for 1, 2 and 3
// threads, shorter fills as prefixes of longer ones (tails of a group and of a chunk), mean and
// stddev applied, and the caller's Rng advanced by exactly one word.
#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <vector>

#include "tensor/cpu.h"
#include "tensor/kernels/normal.h"
#include "tensor/rng.h"
#include "tensor/tensor.h"

using namespace genudc;

namespace {

std::vector<float> fill(int64_t n, uint64_t seed, float mean = 0, float stddev = 1) {
  std::vector<float> v(static_cast<size_t>(n));
  normal_fill(v.data(), n, seed, mean, stddev);
  return v;
}

double normal_cdf(double x) { return 0.5 * std::erfc(-x / std::sqrt(2.0)); }

// Correlation of a[i] and b[i].
double correlation(const std::vector<double>& a, const std::vector<double>& b) {
  const double n = double(a.size());
  double sa = 0, sb = 0, saa = 0, sbb = 0, sab = 0;
  for (size_t i = 0; i < a.size(); ++i) {
    sa += a[i], sb += b[i], saa += a[i] * a[i], sbb += b[i] * b[i], sab += a[i] * b[i];
  }
  const double ca = saa / n - (sa / n) * (sa / n), cb = sbb / n - (sb / n) * (sb / n);
  return (sab / n - (sa / n) * (sb / n)) / std::sqrt(ca * cb);
}

}  // namespace

TEST_CASE("normal fill: moments, tails, Kolmogorov-Smirnov, uncorrelated pairs", "[tensor][rng]") {
  const int64_t n = int64_t(1) << 22;  // the paper-64 diffusion noise of batch 16: 16 x 64 x 16^3
  const std::vector<float> v = fill(n, 12345);
  double s = 0, s2 = 0, s4 = 0, vmax = 0;
  int64_t over3 = 0, over4 = 0;
  for (float x : v) {
    REQUIRE(std::isfinite(x));
    s += x, s2 += double(x) * x, s4 += double(x) * x * x * x;
    over3 += std::abs(x) > 3, over4 += std::abs(x) > 4;
    vmax = std::max(vmax, double(std::abs(x)));
  }
  // Bounds at 5 standard errors: mean 1/sqrt(n), variance sqrt(2/n), 4th moment (3) sqrt(96/n).
  const double N = double(n);
  CHECK(std::abs(s / N) < 5 / std::sqrt(N));
  CHECK(std::abs(s2 / N - 1) < 5 * std::sqrt(2 / N));
  CHECK(std::abs(s4 / N - 3) < 5 * std::sqrt(96 / N));
  // Two-sided tail counts against the binomial (P(|z| > 3) = 2.70e-3, P(|z| > 4) = 6.33e-5).
  for (const auto& [count, p] : {std::pair{over3, 2 * normal_cdf(-3)}, std::pair{over4, 2 * normal_cdf(-4)}})
    CHECK(std::abs(double(count) - N * p) < 5 * std::sqrt(N * p));
  CHECK(vmax > 4.5);   // 4M draws reach past 4.5 sigma (P(none) ~ e^-28)
  CHECK(vmax < 6.67);  // the largest radius from 31 bits: sqrt(2 ln 2^32)

  // Kolmogorov-Smirnov on every 4th value (1M): D sqrt(m) < 1.95 at the 0.1 % level.
  std::vector<double> sorted;
  for (int64_t i = 0; i < n; i += 4) sorted.push_back(v[size_t(i)]);
  std::sort(sorted.begin(), sorted.end());
  const double m = double(sorted.size());
  double d = 0;
  for (size_t i = 0; i < sorted.size(); ++i) {
    const double F = normal_cdf(sorted[i]);
    d = std::max({d, double(i + 1) / m - F, F - double(i) / m});
  }
  CHECK(d * std::sqrt(m) < 1.95);

  // The pair of one Box-Muller draw (out[16k + j], out[16k + 8 + j]), neighbours in one half, and the
  // same position in two chunks: uncorrelated, and so are their squares (a shared radius would show).
  std::vector<double> a, b, a2, b2, c, e, f, g;
  for (int64_t k = 0; k + 16 <= n; k += 16)
    for (int j = 0; j < 8; ++j) {
      const double x = v[size_t(k + j)], y = v[size_t(k + 8 + j)];
      a.push_back(x), b.push_back(y), a2.push_back(x * x), b2.push_back(y * y);
      if (j < 7) c.push_back(x), e.push_back(v[size_t(k + j + 1)]);
      if (k + j + kNormalChunk < n) f.push_back(x), g.push_back(v[size_t(k + j + kNormalChunk)]);
    }
  const double bound = 5 / std::sqrt(double(a.size()));
  CHECK(std::abs(correlation(a, b)) < bound);
  CHECK(std::abs(correlation(a2, b2)) < bound);
  CHECK(std::abs(correlation(c, e)) < bound);
  CHECK(std::abs(correlation(f, g)) < bound);
}

TEST_CASE("normal fill: same bits for 1, 2, 3 threads, prefixes, mean and stddev, one word of the Rng",
          "[tensor][rng][threads]") {
  const int threads = num_threads();
  const int64_t n = 37 * kNormalChunk + 11;
  std::vector<std::vector<float>> runs;
  for (int t : {1, 2, 3}) {
    set_num_threads(t);
    runs.push_back(fill(n, 7));
  }
  set_num_threads(threads);
  REQUIRE(runs[0] == runs[1]);
  REQUIRE(runs[0] == runs[2]);
  REQUIRE(fill(n, 8) != runs[0]);

  for (int64_t m : {int64_t(1), int64_t(15), int64_t(17), kNormalChunk - 1, kNormalChunk + 1, 3 * kNormalChunk + 5}) {
    INFO("n = " << m);
    const std::vector<float> p = fill(m, 7);
    REQUIRE(std::equal(p.begin(), p.end(), runs[0].begin()));
  }
  const std::vector<float> scaled = fill(1000, 7, 2.0f, 3.0f);
  for (size_t i = 0; i < scaled.size(); ++i) REQUIRE(scaled[i] == Approx(2.0f + 3.0f * runs[0][i]).margin(1e-5));

  Rng a(5), b(5);
  const Tensor t = Tensor::normal({3, 1000}, 2.0f, 3.0f, a);
  const uint64_t seed = b.next_u64();
  REQUIRE(a.next_u64() == b.next_u64());
  const std::vector<float> expect = fill(3000, seed, 2.0f, 3.0f);
  REQUIRE(std::equal(expect.begin(), expect.end(), t.data()));
}
