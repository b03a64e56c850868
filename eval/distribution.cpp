#include "distribution.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

namespace genudc {

MmdCov mmd_cov(const std::vector<double>& d_gr, int n_gen, int n_ref) {
  if (n_gen <= 0 || n_ref <= 0 || d_gr.size() != size_t(n_gen) * n_ref)
    throw std::invalid_argument("mmd/cov: distance matrix must be n_gen x n_ref, both >= 1");
  MmdCov r;
  double sum = 0;
  for (int j = 0; j < n_ref; ++j) {
    double best = std::numeric_limits<double>::infinity();
    for (int i = 0; i < n_gen; ++i) best = std::min(best, d_gr[size_t(i) * n_ref + j]);
    sum += best;
  }
  r.mmd = sum / n_ref;
  std::vector<char> covered(n_ref, 0);
  for (int i = 0; i < n_gen; ++i) {
    int arg = 0;
    for (int j = 1; j < n_ref; ++j)
      if (d_gr[size_t(i) * n_ref + j] < d_gr[size_t(i) * n_ref + arg]) arg = j;
    covered[arg] = 1;
  }
  int c = 0;
  for (char v : covered) c += v;
  r.cov = double(c) / n_ref;
  return r;
}

double one_nna(const std::vector<double>& d_rr, const std::vector<double>& d_gg, const std::vector<double>& d_gr,
               int n_gen, int n_ref) {
  if (n_gen <= 0 || n_ref <= 0 || d_rr.size() != size_t(n_ref) * n_ref || d_gg.size() != size_t(n_gen) * n_gen ||
      d_gr.size() != size_t(n_gen) * n_ref)
    throw std::invalid_argument("1-NNA: matrices must be n_ref x n_ref, n_gen x n_gen and n_gen x n_ref");
  const int n = n_ref + n_gen;  // index k < n_ref: reference k; else generated k - n_ref
  auto dist = [&](int a, int b) {
    const bool ra = a < n_ref, rb = b < n_ref;
    if (ra && rb) return d_rr[size_t(a) * n_ref + b];
    if (!ra && !rb) return d_gg[size_t(a - n_ref) * n_gen + (b - n_ref)];
    if (ra) return d_gr[size_t(b - n_ref) * n_ref + a];
    return d_gr[size_t(a - n_ref) * n_ref + b];
  };
  double correct = 0;
  for (int a = 0; a < n; ++a) {
    double best = std::numeric_limits<double>::infinity();
    for (int b = 0; b < n; ++b)
      if (b != a) best = std::min(best, dist(a, b));
    int same = 0, tied = 0;
    for (int b = 0; b < n; ++b)
      if (b != a && dist(a, b) == best) {
        ++tied;
        same += (b < n_ref) == (a < n_ref);
      }
    if (best == 0) {  // the point itself is one of the indistinguishable candidates
      ++tied;
      ++same;
    }
    correct += double(same) / tied;
  }
  return correct / n;
}

namespace {

double median_of(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  const size_t n = v.size();
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

}  // namespace

Novelty novelty(const std::vector<double>& d_rr, const std::vector<double>& d_gr, int n_gen, int n_ref) {
  if (n_gen <= 0 || n_ref < 2 || d_rr.size() != size_t(n_ref) * n_ref || d_gr.size() != size_t(n_gen) * n_ref)
    throw std::invalid_argument("novelty: matrices must be n_ref x n_ref (n_ref >= 2) and n_gen x n_ref");
  Novelty r;
  std::vector<double> nn_ref(size_t(n_ref), std::numeric_limits<double>::infinity());
  for (int a = 0; a < n_ref; ++a)
    for (int b = 0; b < n_ref; ++b)
      if (b != a) nn_ref[size_t(a)] = std::min(nn_ref[size_t(a)], d_rr[size_t(a) * n_ref + b]);
  r.nn_gen.assign(size_t(n_gen), std::numeric_limits<double>::infinity());
  for (int g = 0; g < n_gen; ++g)
    for (int j = 0; j < n_ref; ++j) r.nn_gen[size_t(g)] = std::min(r.nn_gen[size_t(g)], d_gr[size_t(g) * n_ref + j]);
  r.nn_gen_median = median_of(r.nn_gen);
  r.nn_ref_median = median_of(nn_ref);
  r.ratio = r.nn_ref_median > 0 ? r.nn_gen_median / r.nn_ref_median : std::numeric_limits<double>::infinity();
  // 10th percentile, nearest rank: the smallest value with at least 10 % of the references at or below it.
  std::sort(nn_ref.begin(), nn_ref.end());
  r.copy_threshold = nn_ref[size_t(std::max(0, int(std::ceil(0.1 * n_ref)) - 1))];
  int copies = 0;
  for (double d : r.nn_gen) copies += d < r.copy_threshold;
  r.copy_share = double(copies) / n_gen;
  return r;
}

}  // namespace genudc
