#include "jsd.h"

#include <nanoflann.hpp>

#include <cmath>
#include <memory>
#include <stdexcept>

namespace genudc {

namespace {

struct Grid {
  std::vector<Vec3f> points;       // kept grid points
  std::vector<int> index_of_cell;  // (28^3,): kept index or -1
  size_t kdtree_get_point_count() const { return points.size(); }
  float kdtree_get_pt(size_t i, size_t d) const { return points[i][d]; }
  template <class B>
  bool kdtree_get_bbox(B&) const { return false; }
};

using GridTree = nanoflann::KDTreeSingleIndexAdaptor<nanoflann::L2_Simple_Adaptor<float, Grid>, Grid, 3, size_t>;

const Grid& grid() {
  static const Grid g = [] {
    Grid g;
    const int r = kJsdResolution;
    g.index_of_cell.assign(size_t(r) * r * r, -1);
    for (int i = 0; i < r; ++i)
      for (int j = 0; j < r; ++j)
        for (int k = 0; k < r; ++k) {
          const double x = double(i) / (r - 1) - 0.5, y = double(j) / (r - 1) - 0.5, z = double(k) / (r - 1) - 0.5;
          if (std::sqrt(x * x + y * y + z * z) <= 0.5) {
            g.index_of_cell[(size_t(i) * r + j) * r + k] = int(g.points.size());
            g.points.push_back({float(x), float(y), float(z)});
          }
        }
    return g;
  }();
  return g;
}

}  // namespace

int jsd_grid_size() { return int(grid().points.size()); }

std::vector<int64_t> jsd_grid_counts(const std::vector<PointCloud>& set) {
  const Grid& g = grid();
  static const GridTree tree(3, g, nanoflann::KDTreeSingleIndexAdaptorParams(10));
  const int r = kJsdResolution;
  std::vector<int64_t> counts(g.points.size(), 0);
  for (const PointCloud& pc : set) check_cloud(pc, "jsd");  // a NaN would index outside the grid
  for (const PointCloud& pc : set)
    for (const Vec3f& p : pc) {
      // The nearest grid point of the full grid is the nearest kept one whenever it is kept.
      int c[3];
      for (int d = 0; d < 3; ++d) c[d] = std::min(r - 1, std::max(0, int(std::lround((double(p[d]) + 0.5) * (r - 1)))));
      int idx = g.index_of_cell[(size_t(c[0]) * r + c[1]) * r + c[2]];
      if (idx < 0) {
        size_t nn;
        float d2;
        tree.knnSearch(p.data(), 1, &nn, &d2);
        idx = int(nn);
      }
      ++counts[idx];
    }
  return counts;
}

double jsd_from_counts(const std::vector<int64_t>& p, const std::vector<int64_t>& q) {
  if (p.size() != q.size()) throw std::invalid_argument("jsd: count vectors differ in size");
  double sp = 0, sq = 0;
  for (size_t i = 0; i < p.size(); ++i) {
    sp += double(p[i]);
    sq += double(q[i]);
  }
  if (!(sp > 0) || !(sq > 0)) throw std::invalid_argument("jsd: an empty set of points");
  auto h_term = [](double x) { return x > 0 ? -x * std::log2(x) : 0.0; };
  double hp = 0, hq = 0, hm = 0;
  for (size_t i = 0; i < p.size(); ++i) {
    const double a = p[i] / sp, b = q[i] / sq;
    hp += h_term(a);
    hq += h_term(b);
    hm += h_term((a + b) / 2);
  }
  return std::max(0.0, hm - (hp + hq) / 2);
}

double jsd_between_sets(const std::vector<PointCloud>& gen, const std::vector<PointCloud>& ref) {
  return jsd_from_counts(jsd_grid_counts(gen), jsd_grid_counts(ref));
}

}  // namespace genudc
