// Exact EMD: the Hungarian method (shortest augmenting paths with potentials, O(n^3), double).
#include <cmath>
#include <limits>
#include <stdexcept>

#include "emd.h"

namespace genudc {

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

double emd_exact(const PointCloud& a, const PointCloud& b) {
  check_emd_pair(a, b);
  const int n = int(a.size());
  std::vector<double> cost(size_t(n) * n);
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j) {
      const double dx = double(a[i][0]) - b[j][0], dy = double(a[i][1]) - b[j][1], dz = double(a[i][2]) - b[j][2];
      cost[size_t(i) * n + j] = std::sqrt(dx * dx + dy * dy + dz * dz);
    }
  return assignment_exact(cost, n) / n;
}

}  // namespace genudc
