#include "dataset.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "tensor/rng.h"

namespace genudc {

namespace {

// Fisher-Yates with the project Rng.
void shuffle(std::vector<int>& v, Rng& rng) {
  for (size_t i = v.size(); i > 1; --i) std::swap(v[i - 1], v[size_t(rng.below(i))]);
}

uint64_t mix(uint64_t a, uint64_t b) { return a * 0x9e3779b97f4a7c15ULL ^ (b + 0x632be59bd9b4e019ULL + (a << 6) + (a >> 2)); }

void check_picks(const std::vector<UdcGrid>& data, const std::vector<BatchSampler::Pick>& picks) {
  if (picks.empty()) throw std::invalid_argument("empty batch");
  for (const auto& p : picks)
    if (p.item < 0 || size_t(p.item) >= data.size()) throw std::invalid_argument("batch item out of range");
}

// Copies sample `pick` (symmetry applied) into f / v rows as 2x - 1 (either may be null).
void fill(const UdcGrid& s, int symmetry, float* f, float* v) {
  std::vector<uint8_t> F;
  std::vector<float> V;
  const std::vector<uint8_t>* pf = &s.F;
  const std::vector<float>* pv = &s.V;
  if (symmetry != 0) {
    apply_symmetry(grid_symmetry(symmetry), s.X, s.F, s.V, F, V);
    pf = &F;
    pv = &V;
  }
  const size_t n = pf->size();
  if (f)
    for (size_t i = 0; i < n; ++i) f[i] = (*pf)[i] ? 1.0f : -1.0f;
  if (v)
    for (size_t i = 0; i < n; ++i) v[i] = 2.0f * (*pv)[i] - 1.0f;
}

}  // namespace

Split make_split(int n, double holdout_fraction, uint64_t seed) {
  if (n < 1) throw std::invalid_argument("make_split: no samples");
  std::vector<int> order(static_cast<size_t>(n));
  for (int i = 0; i < n; ++i) order[size_t(i)] = i;
  Rng rng(mix(seed, 0x5b117));
  shuffle(order, rng);
  const int held = std::min(n - 1, int(std::lround(holdout_fraction * n)));
  Split s;
  s.holdout.assign(order.begin(), order.begin() + held);
  s.train.assign(order.begin() + held, order.end());
  std::sort(s.train.begin(), s.train.end());
  std::sort(s.holdout.begin(), s.holdout.end());
  return s;
}

BatchSampler::BatchSampler(std::vector<int> items, int batch_size, uint64_t seed, std::vector<int> symmetries)
    : items_(std::move(items)), batch_size_(batch_size), seed_(seed), symmetries_(std::move(symmetries)) {
  if (items_.empty()) throw std::invalid_argument("BatchSampler: no training items");
  if (symmetries_.empty()) throw std::invalid_argument("BatchSampler: empty symmetry set");
  for (int s : symmetries_)
    if (s < 0 || s >= kNumGridSymmetries) throw std::invalid_argument("BatchSampler: symmetry index out of range");
  if (batch_size_ < 1) throw std::invalid_argument("BatchSampler: batch size must be >= 1");
}

std::vector<int> BatchSampler::permutation(int64_t epoch) const {
  std::vector<int> p = items_;
  Rng rng(mix(seed_, uint64_t(epoch) + 1));
  shuffle(p, rng);
  return p;
}

std::vector<BatchSampler::Pick> BatchSampler::batch(int64_t step) const {
  const int64_t n = int64_t(items_.size());
  std::vector<Pick> out;
  int64_t epoch = -1;
  std::vector<int> perm;
  for (int b = 0; b < batch_size_; ++b) {
    const int64_t j = step * batch_size_ + b;
    if (j / n != epoch) {
      epoch = j / n;
      perm = permutation(epoch);
    }
    int sym = 0;
    if (symmetries_.size() > 1) {
      Rng rng(mix(seed_ ^ 0xa5a5a5a5ULL, uint64_t(j)));
      sym = symmetries_[size_t(rng.below(symmetries_.size()))];
    }
    out.push_back({perm[size_t(j % n)], sym});
  }
  return out;
}

void batch_fv(const std::vector<UdcGrid>& data, const std::vector<BatchSampler::Pick>& picks, Tensor& f, Tensor& v) {
  check_picks(data, picks);
  const int64_t X = data[size_t(picks[0].item)].X, N = int64_t(picks.size()), per = 3 * X * X * X;
  f = Tensor::empty({N, 3, X, X, X});
  v = Tensor::empty({N, 3, X, X, X});
  for (int64_t n = 0; n < N; ++n)
    fill(data[size_t(picks[size_t(n)].item)], picks[size_t(n)].symmetry, f.data() + n * per, v.data() + n * per);
}

Tensor batch_f(const std::vector<UdcGrid>& data, const std::vector<BatchSampler::Pick>& picks) {
  check_picks(data, picks);
  const int64_t X = data[size_t(picks[0].item)].X, N = int64_t(picks.size()), per = 3 * X * X * X;
  Tensor f = Tensor::empty({N, 3, X, X, X});
  for (int64_t n = 0; n < N; ++n)
    fill(data[size_t(picks[size_t(n)].item)], picks[size_t(n)].symmetry, f.data() + n * per, nullptr);
  return f;
}

Tensor vertex_mask(const Tensor& f) {
  if (f.dim() != 5 || f.size(1) != 3 || f.size(2) != f.size(3) || f.size(2) != f.size(4))
    throw std::invalid_argument("vertex_mask: expected F (N, 3, X, X, X), got " + f.shape().str());
  const Tensor fc = f.contiguous();
  const int64_t n = f.size(0), X = f.size(2), n3 = X * X * X;
  Tensor mask = Tensor::zeros({n, 1, X, X, X});
  for (int64_t b = 0; b < n; ++b) {
    const float* F = fc.data() + b * 3 * n3;
    float* M = mask.data() + b * n3;
    for (int i = 0; i < X; ++i)
      for (int j = 0; j < X; ++j)
        for (int k = 0; k < X; ++k) M[(i * X + j) * X + k] = cube_has_vertex(F, int(X), i, j, k) ? 1.0f : 0.0f;
  }
  return mask;
}

}  // namespace genudc
