#include "emd.h"

#include <immintrin.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

#include "tensor/cpu.h"

namespace genudc {

EmdMethod parse_emd_method(const std::string& name) {
  if (name == "exact") return EmdMethod::exact;
  if (name == "approx" || name == "auction") return EmdMethod::auction;
  throw std::invalid_argument("unknown EMD method '" + name + "' (approx, exact)");
}

const char* emd_method_name(EmdMethod m) { return m == EmdMethod::exact ? "exact-hungarian" : "auction"; }

double assignment_exact(const std::vector<double>& cost, int n, std::vector<int>* match) {
  if (n <= 0 || cost.size() != size_t(n) * n) throw std::invalid_argument("assignment: cost must be n x n, n >= 1");
  // Rows i = 1..n, columns j = 1..n (0 is the virtual start column). u, v: dual potentials; p[j]: row
  // matched to column j; way[j]: previous column on the shortest augmenting path.
  const double inf = std::numeric_limits<double>::infinity();
  std::vector<double> u(n + 1, 0), v(n + 1, 0), minv(n + 1);
  std::vector<int> p(n + 1, 0), way(n + 1, 0);
  std::vector<char> used(n + 1);
  for (int i = 1; i <= n; ++i) {
    p[0] = i;
    int j0 = 0;
    std::fill(minv.begin(), minv.end(), inf);
    std::fill(used.begin(), used.end(), 0);
    do {
      used[j0] = 1;
      const int i0 = p[j0];
      const double* row = &cost[size_t(i0 - 1) * n];
      double delta = inf;
      int j1 = 0;
      for (int j = 1; j <= n; ++j) {
        if (used[j]) continue;
        const double cur = row[j - 1] - u[i0] - v[j];
        if (cur < minv[j]) {
          minv[j] = cur;
          way[j] = j0;
        }
        if (minv[j] < delta) {
          delta = minv[j];
          j1 = j;
        }
      }
      for (int j = 0; j <= n; ++j) {
        if (used[j]) {
          u[p[j]] += delta;
          v[j] -= delta;
        } else {
          minv[j] -= delta;
        }
      }
      j0 = j1;
    } while (p[j0] != 0);
    do {  // augment along the path
      const int j1 = way[j0];
      p[j0] = p[j1];
      j0 = j1;
    } while (j0 != 0);
  }
  double total = 0;
  if (match) match->assign(n, -1);
  for (int j = 1; j <= n; ++j) {
    total += cost[size_t(p[j] - 1) * n + (j - 1)];
    if (match) (*match)[p[j] - 1] = j - 1;
  }
  return total;
}

static void check_pair(const PointCloud& a, const PointCloud& b) {
  if (a.empty() || a.size() != b.size())
    throw std::invalid_argument("emd: the two clouds need the same, non-zero number of points (" + std::to_string(a.size()) +
                                " vs " + std::to_string(b.size()) + ")");
}

double emd_exact(const PointCloud& a, const PointCloud& b) {
  check_pair(a, b);
  const int n = int(a.size());
  std::vector<double> cost(size_t(n) * n);
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j) {
      const double dx = double(a[i][0]) - b[j][0], dy = double(a[i][1]) - b[j][1], dz = double(a[i][2]) - b[j][2];
      cost[size_t(i) * n + j] = std::sqrt(dx * dx + dy * dy + dz * dz);
    }
  return assignment_exact(cost, n) / n;
}

namespace detail {

TwoMin row_two_min_avx2(const float* cost, const float* price, int n) {
  __m256 m1 = _mm256_set1_ps(INFINITY), m2 = m1;
  __m256i idx = _mm256_setzero_si256(), j = _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7);
  const __m256i step = _mm256_set1_epi32(8);
  for (int k = 0; k < n; k += 8) {
    const __m256 v = _mm256_add_ps(_mm256_loadu_ps(cost + k), _mm256_loadu_ps(price + k));
    const __m256 lt = _mm256_cmp_ps(v, m1, _CMP_LT_OQ);
    m2 = _mm256_min_ps(m2, _mm256_max_ps(m1, v));
    m1 = _mm256_min_ps(m1, v);
    idx = _mm256_castps_si256(_mm256_blendv_ps(_mm256_castsi256_ps(idx), _mm256_castsi256_ps(j), lt));
    j = _mm256_add_epi32(j, step);
  }
  alignas(32) float a1[8], a2[8];
  alignas(32) int ai[8];
  _mm256_store_ps(a1, m1);
  _mm256_store_ps(a2, m2);
  _mm256_store_si256(reinterpret_cast<__m256i*>(ai), idx);
  TwoMin r{INFINITY, INFINITY, 0};
  int lane = 0;
  for (int l = 0; l < 8; ++l)
    if (a1[l] < r.best || (a1[l] == r.best && ai[l] < r.arg)) {
      r.best = a1[l];
      r.arg = ai[l];
      lane = l;
    }
  for (int l = 0; l < 8; ++l) {
    r.second = std::fmin(r.second, a2[l]);
    if (l != lane) r.second = std::fmin(r.second, a1[l]);
  }
  return r;
}

void distance_row_avx2(float px, float py, float pz, const float* bx, const float* by, const float* bz, int m, float* out) {
  const __m256 x = _mm256_set1_ps(px), y = _mm256_set1_ps(py), z = _mm256_set1_ps(pz);
  for (int j = 0; j < m; j += 8) {
    const __m256 dx = _mm256_sub_ps(x, _mm256_loadu_ps(bx + j)), dy = _mm256_sub_ps(y, _mm256_loadu_ps(by + j)),
                 dz = _mm256_sub_ps(z, _mm256_loadu_ps(bz + j));
    _mm256_storeu_ps(out + j, _mm256_sqrt_ps(_mm256_fmadd_ps(dz, dz, _mm256_fmadd_ps(dy, dy, _mm256_mul_ps(dx, dx)))));
  }
}

}  // namespace detail

namespace {

// Largest over 16 interleaved lanes of each lane's smallest (rank 1) or second-smallest (rank 2)
// value: at least 16 * rank entries of the row are <= it. Plain lane loops, which the compiler vectorises.
float lane_threshold(const float* row, int m, int rank) {
  float m1[16], m2[16];
  for (int l = 0; l < 16; ++l) m1[l] = m2[l] = INFINITY;
  for (int k = 0; k < m; k += 16)
    for (int l = 0; l < 16; ++l) {
      const float v = row[k + l];
      m2[l] = std::min(m2[l], std::max(m1[l], v));
      m1[l] = std::min(m1[l], v);
    }
  float t = -INFINITY;
  for (int l = 0; l < 16; ++l) t = std::max(t, rank == 1 ? m1[l] : m2[l]);
  return t;
}


int collect_below_scalar(const float* row, int n, float tau, int* idx, float* cost) {
  int c = 0;
  for (int j = 0; j < n; ++j)
    if (row[j] <= tau) {
      idx[c] = j;
      cost[c++] = row[j];
    }
  return c;
}

detail::TwoMin candidates_two_min_scalar(const float* cost, const int* idx, const float* price, int count) {
  detail::TwoMin r{INFINITY, INFINITY, -1};
  for (int k = 0; k < count; ++k) {  // ascending object index: ties keep the lowest
    const float v = cost[k] + price[idx[k]];
    if (v < r.best) {
      r.second = r.best;
      r.best = v;
      r.arg = idx[k];
    } else if (v < r.second) {
      r.second = v;
    }
  }
  return r;
}

}  // namespace

double emd_auction(const PointCloud& a, const PointCloud& b, const AuctionOptions& opt, AuctionStats* stats) {
  check_pair(a, b);
  if (!(opt.eps_final_rel > 0) || !(opt.eps_factor > 1)) throw std::invalid_argument("emd auction: bad options");
  const int n = int(a.size());
  const int m = (n + 15) / 16 * 16;  // columns padded for the SIMD scans
  thread_local std::vector<float> price, bx, by, bz, row, values, cand_cost, tau, scratch_cost;
  thread_local std::vector<int> owner, assigned, stack, cand_idx, cand_count, scratch_idx;
  // b as x[], y[], z[]; the padding columns sit 1e15 away (never affordable, finite).
  bx.assign(m, 1e15f);
  by.assign(m, 1e15f);
  bz.assign(m, 1e15f);
  double lo[3] = {INFINITY, INFINITY, INFINITY}, hi[3] = {-INFINITY, -INFINITY, -INFINITY};
  for (int j = 0; j < n; ++j) {
    bx[j] = b[j][0];
    by[j] = b[j][1];
    bz[j] = b[j][2];
    for (int k = 0; k < 3; ++k) {
      lo[k] = std::min({lo[k], double(a[j][k]), double(b[j][k])});
      hi[k] = std::max({hi[k], double(a[j][k]), double(b[j][k])});
    }
  }
  const double diameter = std::sqrt((hi[0] - lo[0]) * (hi[0] - lo[0]) + (hi[1] - lo[1]) * (hi[1] - lo[1]) +
                                    (hi[2] - lo[2]) * (hi[2] - lo[2]));
  const bool avx512 = best_isa() == Isa::avx512;
  const auto scan = avx512 ? detail::row_two_min_avx512 : detail::row_two_min_avx2;
  const auto distance_row = avx512 ? detail::distance_row_avx512 : detail::distance_row_avx2;
  const auto collect_below = avx512 ? detail::collect_below_avx512 : collect_below_scalar;
  const auto candidates_two_min = avx512 ? detail::candidates_two_min_avx512 : candidates_two_min_scalar;

  // Candidates: for each a_i the objects whose value cost + price was <= tau_i when the list was
  // built (at least 32 of them). Prices never fall during the auction, so every other object is still
  // worth more than tau_i: when a bid's second-best value over the candidates is <= tau_i, the
  // candidates hold the true best and second best, and the bid is exactly the one a full scan would
  // make. Otherwise the bid rescans the whole row and rebuilds the list with the current prices.
  // No n x n matrix is stored.
  constexpr int kCap = 96;
  row.resize(m);
  values.resize(m);
  scratch_idx.resize(m + 16);
  scratch_cost.resize(m + 16);
  tau.assign(n, -INFINITY);
  cand_count.assign(n, 0);
  cand_idx.resize(size_t(n) * kCap);
  cand_cost.resize(size_t(n) * kCap);
  price.assign(m, 0.f);
  // row holds the costs of a_i; rebuild i's candidates from them and the current prices.
  auto rebuild = [&](int i) {
    for (int j = 0; j < m; ++j) values[j] = row[j] + price[j];
    int c = 0;
    float t = INFINITY;
    for (int rank = 2; rank >= 1; --rank) {  // >= 32 candidates, or >= 16 if that overflows kCap
      t = lane_threshold(values.data(), m, rank);
      c = collect_below(values.data(), n, t, scratch_idx.data(), scratch_cost.data());
      if (c <= kCap) break;
    }
    if (c > kCap) c = 0;  // pathological ties: this row always rescans
    int* idx = &cand_idx[size_t(i) * kCap];
    float* cst = &cand_cost[size_t(i) * kCap];
    for (int k = 0; k < c; ++k) {
      idx[k] = scratch_idx[k];
      cst[k] = row[idx[k]];
    }
    cand_count[i] = c;
    tau[i] = c == 0 ? -INFINITY : c == n ? INFINITY : t;  // all candidates: nothing outside to bound
  };
  for (int i = 0; i < n; ++i) {
    distance_row(a[i][0], a[i][1], a[i][2], bx.data(), by.data(), bz.data(), m, row.data());
    rebuild(i);
  }
  owner.assign(m, -1);
  assigned.assign(n, -1);
  const double eps_final = std::max(opt.eps_final_rel * diameter, 1e-30);
  double eps = std::max(diameter / opt.eps_factor, eps_final);
  AuctionStats st;
  st.eps_final = eps_final;
  for (;;) {
    ++st.phases;
    // A phase: everyone unassigned, prices kept (epsilon scaling), bid until all are assigned.
    std::fill(owner.begin(), owner.end(), -1);
    std::fill(assigned.begin(), assigned.end(), -1);
    stack.resize(n);
    for (int i = 0; i < n; ++i) stack[i] = n - 1 - i;
    const float e = float(eps);
    while (!stack.empty()) {
      const int i = stack.back();
      stack.pop_back();
      detail::TwoMin r = candidates_two_min(&cand_cost[size_t(i) * kCap], &cand_idx[size_t(i) * kCap], price.data(),
                                            cand_count[i]);
      if (!(r.second <= tau[i])) {
        distance_row(a[i][0], a[i][1], a[i][2], bx.data(), by.data(), bz.data(), m, row.data());
        r = scan(row.data(), price.data(), m);
        rebuild(i);
        ++st.full_scans;
      }
      price[r.arg] += (r.second - r.best) + e;  // the bid: raise the price until i is indifferent, plus eps
      if (owner[r.arg] >= 0) {
        assigned[owner[r.arg]] = -1;
        stack.push_back(owner[r.arg]);
      }
      owner[r.arg] = i;
      assigned[i] = r.arg;
      ++st.bids;
    }
    if (eps <= eps_final) break;
    eps = std::max(eps / opt.eps_factor, eps_final);
  }
  double total = 0;
  for (int i = 0; i < n; ++i) {
    const Vec3f &p = a[i], &q = b[assigned[i]];
    const double dx = double(p[0]) - q[0], dy = double(p[1]) - q[1], dz = double(p[2]) - q[2];
    total += std::sqrt(dx * dx + dy * dy + dz * dz);
  }
  if (stats) *stats = st;
  return total / n;
}

double emd(const PointCloud& a, const PointCloud& b, EmdMethod method) {
  return method == EmdMethod::exact ? emd_exact(a, b) : emd_auction(a, b);
}

std::vector<double> emd_matrix(const std::vector<PointCloud>& a, const std::vector<PointCloud>& b, bool same_set,
                               EmdMethod method, Progress* progress) {
  // A set against itself: i < j only, mirrored (the auction's value may differ by at most eps_final
  // between the two bidding directions; the mirrored matrix uses the i-bids-for-j one).
  return pairwise_matrix(int(a.size()), int(b.size()), same_set, [&](int i, int j) { return emd(a[i], b[j], method); },
                         progress);
}

}  // namespace genudc
