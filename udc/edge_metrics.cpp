#include "edge_metrics.h"

#include <cmath>

#include "point_tree.h"

namespace genudc {

std::vector<uint8_t> sharp_edge_samples(const std::vector<Vec3d>& points, const std::vector<Vec3d>& normals,
                                        double unit) {
  const PointTree tree(points);
  const double r = kEdgeRadius * unit;
  const int64_t n = int64_t(points.size());
  std::vector<uint8_t> flag(size_t(n), 0);
#pragma omp parallel for schedule(static)
  for (int64_t i = 0; i < n; ++i) {
    const Vec3d& ni = normals[size_t(i)];
    flag[size_t(i)] = tree.any_within(points[size_t(i)], r * r, [&](int32_t j) {
      const Vec3d& nj = normals[size_t(j)];
      return std::fabs(ni[0] * nj[0] + ni[1] * nj[1] + ni[2] * nj[2]) < kEdgeMaxCos;
    });
  }
  return flag;
}

namespace {

std::vector<Vec3d> flagged(const std::vector<Vec3d>& p, const std::vector<uint8_t>& f) {
  std::vector<Vec3d> out;
  for (size_t i = 0; i < p.size(); ++i)
    if (f[i]) out.push_back(p[i]);
  return out;
}

// Mean squared nearest distance from `from` to `to`, and the share below `t`.
void one_way(const std::vector<Vec3d>& from, const PointTree& to, double t, double& mean_d2, double& within) {
  const int64_t n = int64_t(from.size());
  std::vector<double> d2(static_cast<size_t>(n));
#pragma omp parallel for schedule(static)
  for (int64_t i = 0; i < n; ++i) d2[size_t(i)] = to.nearest(from[size_t(i)]);
  double s = 0, w = 0;
  for (double v : d2) {
    s += v;
    w += std::sqrt(v) < t ? 1.0 : 0.0;
  }
  mean_d2 = n > 0 ? s / double(n) : 0.0;
  within = n > 0 ? w / double(n) : 0.0;
}

}  // namespace

EdgeComparison compare_sharp_edges(const std::vector<Vec3d>& pa, const std::vector<Vec3d>& na,
                                   const std::vector<Vec3d>& pb, const std::vector<Vec3d>& nb, double unit) {
  const std::vector<Vec3d> ea = flagged(pa, sharp_edge_samples(pa, na, unit));
  const std::vector<Vec3d> eb = flagged(pb, sharp_edge_samples(pb, nb, unit));
  EdgeComparison r;
  r.edge_samples_a = int64_t(ea.size());
  r.edge_samples_b = int64_t(eb.size());
  if (ea.empty()) {
    r.ecd = 0;
    r.precision = r.recall = 1;
    return r;
  }
  if (eb.empty()) {
    r.ecd = NAN;
    return r;
  }
  const PointTree ta(ea), tb(eb);
  double ab = 0, ba = 0;
  one_way(ea, tb, kEdgeFThreshold * unit, ab, r.recall);
  one_way(eb, ta, kEdgeFThreshold * unit, ba, r.precision);
  r.ecd = (ab + ba) / (unit * unit);
  return r;
}

}  // namespace genudc
