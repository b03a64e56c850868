// Approximate EMD: Bertsekas' forward auction with epsilon scaling and a coarse warm start (emd.h),
// on the point kernels of point_kernels.h.
#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "emd.h"
#include "point_kernels.h"

namespace genudc {

namespace {

double joint_diameter(const PointCloud& a, const PointCloud& b) {
  double lo[3] = {INFINITY, INFINITY, INFINITY}, hi[3] = {-INFINITY, -INFINITY, -INFINITY};
  for (const PointCloud* c : {&a, &b})
    for (const Vec3f& p : *c)
      for (int k = 0; k < 3; ++k) {
        lo[k] = std::min(lo[k], double(p[k]));
        hi[k] = std::max(hi[k], double(p[k]));
      }
  return std::sqrt((hi[0] - lo[0]) * (hi[0] - lo[0]) + (hi[1] - lo[1]) * (hi[1] - lo[1]) + (hi[2] - lo[2]) * (hi[2] - lo[2]));
}

// One auction solve: persons a_i bid for objects b_j, value = |a_i - b_j| + price_j (lower is better).
// Candidates: for each a_i the objects whose value was <= tau_i when its list was built. Prices never
// fall, so every other object is still worth more than tau_i: when a bid's second-best value over the
// candidates is <= tau_i, the candidates hold the true best and second best, and the bid is exactly
// the one a full scan would make. Otherwise the bid rescans the row (one SIMD distance pass, one
// value pass) and rebuilds the list as {j : value_j <= best + delta_i}, delta_i adapted per person
// so that lists hold about kTarget objects. No n x n matrix is stored.
class Auction {
 public:
  static constexpr int kTarget = 64, kCap = 192, kStride = kCap + 16;  // + 16: room for a SIMD store

  // Lays out b (x[], y[], z[], padded to 16 with objects 1e15 away: never affordable, finite) and
  // sets the starting prices (zero when init is empty).
  void reset(const PointCloud& a, const PointCloud& b, double diameter, const std::vector<float>& init) {
    k_ = &point_kernels();
    a_ = &a;
    n_ = int(a.size());
    m_ = (n_ + 15) / 16 * 16;
    bx_.assign(m_, 1e15f);
    by_.assign(m_, 1e15f);
    bz_.assign(m_, 1e15f);
    for (int j = 0; j < n_; ++j) {
      bx_[j] = b[j][0];
      by_[j] = b[j][1];
      bz_[j] = b[j][2];
    }
    price.assign(m_, 0.f);
    std::copy(init.begin(), init.end(), price.begin());
    row_.resize(m_);
    values_.resize(m_);
    cand_idx_.resize(size_t(n_) * kStride);
    cand_cost_.resize(size_t(n_) * kStride);
    cand_count_.assign(n_, 0);
    tau_.assign(n_, -INFINITY);
    delta_.assign(n_, float(diameter * std::sqrt(double(kTarget) / n_) * 0.5));
    owner_.assign(m_, -1);
    assigned.assign(n_, -1);
  }

  // Epsilon phases eps_start, eps_start / factor, ... down to eps_end (the last phase runs at eps_end).
  void run(double eps_start, double eps_end, double factor, int64_t& bids, int64_t& full_scans, int& phases) {
    for (double eps = std::max(eps_start, eps_end);; eps = std::max(eps / factor, eps_end)) {
      ++phases;
      run_phase(float(eps), bids, full_scans);
      if (eps <= eps_end) break;
    }
  }

  std::vector<float> price;  // of the objects (padding included)
  std::vector<int> assigned;  // object of each person after run()

 private:
  // A phase: everyone unassigned, prices kept (epsilon scaling), bid until all are assigned.
  void run_phase(float eps, int64_t& bids, int64_t& full_scans) {
    std::fill(owner_.begin(), owner_.end(), -1);
    std::fill(assigned.begin(), assigned.end(), -1);
    stack_.resize(n_);
    for (int i = 0; i < n_; ++i) stack_[i] = n_ - 1 - i;
    while (!stack_.empty()) {
      const int i = stack_.back();
      stack_.pop_back();
      uint16_t* idx = &cand_idx_[size_t(i) * kStride];
      float* cost = &cand_cost_[size_t(i) * kStride];
      TwoMin r = k_->candidates_two_min(cost, idx, price.data(), cand_count_[i]);
      if (!(r.second <= tau_[i])) {
        r = rescan(i, idx, cost);
        ++full_scans;
      }
      price[r.arg] += (r.second - r.best) + eps;  // the bid: raise the price until i is indifferent, plus eps
      if (owner_[r.arg] >= 0) {
        assigned[owner_[r.arg]] = -1;
        stack_.push_back(owner_[r.arg]);
      }
      owner_[r.arg] = i;
      assigned[i] = r.arg;
      ++bids;
    }
  }

  // The exact best and second best of a_i over all objects; rebuilds i's candidates around them.
  TwoMin rescan(int i, uint16_t* idx, float* cost) {
    const Vec3f& p = (*a_)[i];
    k_->distance_row(p[0], p[1], p[2], bx_.data(), by_.data(), bz_.data(), m_, row_.data());
    const TwoMin r = k_->row_two_min(row_.data(), price.data(), m_, values_.data());
    for (int tries = 0;; ++tries) {
      const float t = r.best + delta_[i];
      const int c = k_->collect_below(values_.data(), row_.data(), n_, t, kCap, idx, cost);
      if (c > kCap && tries < 40) {  // too many: a tighter margin
        delta_[i] *= 0.5f;
        continue;
      }
      if (c < std::min(kTarget / 4, n_) && tries < 3) {  // too few to last: a wider one
        delta_[i] *= 2.f;
        continue;
      }
      if (c > kCap) {  // pathological ties at the best value: no list, this person always rescans
        cand_count_[i] = 0;
        tau_[i] = -INFINITY;
        return r;
      }
      cand_count_[i] = c;
      tau_[i] = c == n_ ? INFINITY : t;  // all objects: nothing outside to bound
      delta_[i] *= std::clamp(std::sqrt(float(kTarget) / float(c)), 0.7f, 1.4f);
      return r;
    }
  }

  const PointKernels* k_ = nullptr;
  const PointCloud* a_ = nullptr;
  int n_ = 0, m_ = 0;
  std::vector<float> bx_, by_, bz_, row_, values_, cand_cost_, tau_, delta_;
  std::vector<int> owner_, stack_, cand_count_;
  std::vector<uint16_t> cand_idx_;
};

// The coarse warm start: prices of b from the auction between evenly strided subsamples of nc points,
// extended to every b_j as max_k (p_k - |b_j - b_k|) and shifted so that the smallest is 0.
std::vector<float> coarse_prices(const PointCloud& a, const PointCloud& b, int nc, double diameter, double eps_start,
                                 double eps_end, double factor, AuctionStats& st) {
  const int n = int(a.size());
  PointCloud ac(nc), bc(nc);
  for (int k = 0; k < nc; ++k) {
    ac[k] = a[size_t(k) * n / nc];
    bc[k] = b[size_t(k) * n / nc];
  }
  thread_local Auction coarse;
  coarse.reset(ac, bc, diameter, {});
  int64_t scans = 0;
  int phases = 0;
  coarse.run(eps_start, eps_end, factor, st.coarse_bids, scans, phases);
  // |b_j - b_k| by the auction's distance kernel, b_k as padded x[], y[], z[] (padding 1e15 away).
  const int mc = (nc + 15) / 16 * 16;
  std::vector<float> cx(mc, 1e15f), cy(mc, 1e15f), cz(mc, 1e15f), dist(mc), p(n);
  for (int k = 0; k < nc; ++k) {
    cx[k] = bc[k][0];
    cy[k] = bc[k][1];
    cz[k] = bc[k][2];
  }
  const DistanceRowFn distance_row = point_kernels().distance_row;
  for (int j = 0; j < n; ++j) {
    distance_row(b[j][0], b[j][1], b[j][2], cx.data(), cy.data(), cz.data(), mc, dist.data());
    float hi = -INFINITY;
    for (int k = 0; k < nc; ++k) hi = std::max(hi, coarse.price[k] - dist[k]);
    p[j] = hi;
  }
  const float lowest = *std::min_element(p.begin(), p.end());
  for (float& v : p) v -= lowest;
  return p;
}

}  // namespace

double emd_auction(const PointCloud& a, const PointCloud& b, const AuctionOptions& opt, AuctionStats* stats) {
  check_emd_pair(a, b);
  if (!(opt.eps_final_rel > 0) || !(opt.eps_factor > 1) || !(opt.coarse_eps_rel > 0))
    throw std::invalid_argument("emd auction: bad options");
  if (a.size() > size_t(kMaxAuctionPoints))
    throw std::invalid_argument("emd auction: at most " + std::to_string(kMaxAuctionPoints) + " points per cloud (got " +
                                std::to_string(a.size()) + "); use fewer --points");
  const int n = int(a.size());
  const double diameter = joint_diameter(a, b);
  AuctionStats st;
  st.eps_final = std::max(opt.eps_final_rel * diameter, 1e-30);
  double eps = std::max(diameter / opt.eps_factor, st.eps_final);
  std::vector<float> init;
  const int nc = opt.coarse_ratio > 1 ? n / opt.coarse_ratio : 0;
  const double eps_coarse = std::max(opt.coarse_eps_rel * diameter, st.eps_final);
  if (nc >= 64 && eps_coarse < eps) {
    init = coarse_prices(a, b, nc, diameter, eps, eps_coarse, opt.eps_factor, st);
    eps = eps_coarse;
  }
  thread_local Auction fine;
  fine.reset(a, b, diameter, init);
  fine.run(eps, st.eps_final, opt.eps_factor, st.bids, st.full_scans, st.phases);
  double total = 0;
  for (int i = 0; i < n; ++i) {
    const Vec3f &p = a[i], &q = b[fine.assigned[i]];
    const double dx = double(p[0]) - q[0], dy = double(p[1]) - q[1], dz = double(p[2]) - q[2];
    total += std::sqrt(dx * dx + dy * dy + dz * dz);
  }
  if (stats) *stats = st;
  return total / n;
}

}  // namespace genudc
