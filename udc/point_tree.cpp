#include "point_tree.h"

#include <algorithm>
#include <cmath>
#include <numeric>

namespace genudc {

namespace {
constexpr int kLeaf = 8;  // ranges up to this size are scanned

double dist2(const Vec3d& a, const Vec3d& b) {
  const double x = a[0] - b[0], y = a[1] - b[1], z = a[2] - b[2];
  return x * x + y * y + z * z;
}
}  // namespace

PointTree::PointTree(std::vector<Vec3d> points) : pts_(std::move(points)), id_(pts_.size()), axis_(pts_.size(), 0) {
  std::iota(id_.begin(), id_.end(), 0);
  build(0, int(pts_.size()));  // permutes id_ only; pts_ is still in input order
  std::vector<Vec3d> ordered(pts_.size());
  for (size_t k = 0; k < id_.size(); ++k) ordered[k] = pts_[size_t(id_[k])];
  pts_.swap(ordered);
}

void PointTree::build(int lo, int hi) {
  if (hi - lo <= kLeaf) return;
  auto at = [&](int slot) -> const Vec3d& { return pts_[size_t(id_[size_t(slot)])]; };
  Vec3d mn = at(lo), mx = mn;
  for (int i = lo; i < hi; ++i)
    for (int a = 0; a < 3; ++a) {
      mn[a] = std::min(mn[a], at(i)[a]);
      mx[a] = std::max(mx[a], at(i)[a]);
    }
  int axis = 0;
  for (int a = 1; a < 3; ++a)
    if (mx[a] - mn[a] > mx[axis] - mn[axis]) axis = a;
  const int mid = (lo + hi) / 2;
  std::nth_element(id_.begin() + lo, id_.begin() + mid, id_.begin() + hi, [&](int32_t x, int32_t y) {
    const double px = pts_[size_t(x)][axis], py = pts_[size_t(y)][axis];
    return px != py ? px < py : x < y;
  });
  axis_[size_t(mid)] = uint8_t(axis);
  build(lo, mid);
  build(mid + 1, hi);
}

double PointTree::nearest(const Vec3d& q, int32_t* index) const {
  double best = INFINITY;
  int32_t at = -1;
  nearest(0, int(pts_.size()), q, best, at);
  if (index) *index = at >= 0 ? id_[size_t(at)] : -1;
  return best;
}

void PointTree::nearest(int lo, int hi, const Vec3d& q, double& best, int32_t& at) const {
  if (hi - lo <= kLeaf) {
    for (int i = lo; i < hi; ++i) {
      const double d = dist2(q, pts_[size_t(i)]);
      if (d < best) best = d, at = i;
    }
    return;
  }
  const int mid = (lo + hi) / 2;
  const double d = dist2(q, pts_[size_t(mid)]);
  if (d < best) best = d, at = mid;
  const double diff = q[axis_[size_t(mid)]] - pts_[size_t(mid)][axis_[size_t(mid)]];
  if (diff < 0) {
    nearest(lo, mid, q, best, at);
    if (diff * diff < best) nearest(mid + 1, hi, q, best, at);
  } else {
    nearest(mid + 1, hi, q, best, at);
    if (diff * diff < best) nearest(lo, mid, q, best, at);
  }
}

bool PointTree::any_within(const Vec3d& q, double r2, const std::function<bool(int32_t)>& visit) const {
  return any_within(0, int(pts_.size()), q, r2, visit);
}

bool PointTree::any_within(int lo, int hi, const Vec3d& q, double r2, const std::function<bool(int32_t)>& visit) const {
  if (hi - lo <= kLeaf) {
    for (int i = lo; i < hi; ++i)
      if (dist2(q, pts_[size_t(i)]) <= r2 && visit(id_[size_t(i)])) return true;
    return false;
  }
  const int mid = (lo + hi) / 2;
  if (dist2(q, pts_[size_t(mid)]) <= r2 && visit(id_[size_t(mid)])) return true;
  const double diff = q[axis_[size_t(mid)]] - pts_[size_t(mid)][axis_[size_t(mid)]];
  if (diff <= 0 || diff * diff <= r2)
    if (any_within(lo, mid, q, r2, visit)) return true;
  if (diff >= 0 || diff * diff <= r2)
    if (any_within(mid + 1, hi, q, r2, visit)) return true;
  return false;
}

}  // namespace genudc
