#include "chamfer.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

#include "point_kernels.h"

namespace genudc {

double chamfer_reference(const PointCloud& a, const PointCloud& b) {
  if (a.empty() || b.empty()) throw std::invalid_argument("chamfer: empty point cloud");
  auto directional = [](const PointCloud& p, const PointCloud& q) {
    double sum = 0;
    for (const Vec3f& u : p) {
      double best = std::numeric_limits<double>::infinity();
      for (const Vec3f& v : q) {
        const double dx = double(u[0]) - v[0], dy = double(u[1]) - v[1], dz = double(u[2]) - v[2];
        best = std::min(best, dx * dx + dy * dy + dz * dz);
      }
      sum += best;
    }
    return sum / double(p.size());
  };
  return directional(a, b) + directional(b, a);
}

ChamferCloud chamfer_prepare(const PointCloud& pc) {
  if (pc.empty()) throw std::invalid_argument("chamfer: empty point cloud");
  check_cloud(pc, "chamfer");
  ChamferCloud c;
  c.n = int(pc.size());
  const size_t padded = (pc.size() + ChamferCloud::kChamferPad - 1) / ChamferCloud::kChamferPad * ChamferCloud::kChamferPad;
  // Padding: far enough never to be a nearest neighbour, small enough that its square is finite.
  const float far = 1e15f;
  c.x.assign(padded, far);
  c.y.assign(padded, far);
  c.z.assign(padded, far);
  for (size_t i = 0; i < pc.size(); ++i) {
    c.x[i] = pc[i][0];
    c.y[i] = pc[i][1];
    c.z[i] = pc[i][2];
  }
  return c;
}

void chamfer_minima(const ChamferCloud& a, const ChamferCloud& b, std::vector<float>& min_a, std::vector<float>& min_b) {
  if (a.n <= 0 || b.n <= 0) throw std::invalid_argument("chamfer: empty point cloud");
  thread_local std::vector<float> scratch, mb;
  scratch.resize(size_t(a.n) * 16);
  mb.resize(b.x.size());
  min_a.resize(a.n);
  point_kernels().chamfer_minima(a.x.data(), a.y.data(), a.z.data(), a.n, b.x.data(), b.y.data(), b.z.data(), int(b.x.size()), min_a.data(),
         mb.data(), scratch.data());
  min_b.assign(mb.begin(), mb.begin() + b.n);
}

double chamfer(const ChamferCloud& a, const ChamferCloud& b) {
  thread_local std::vector<float> min_a, min_b;
  chamfer_minima(a, b, min_a, min_b);
  double sa = 0, sb = 0;
  for (float v : min_a) sa += v;
  for (float v : min_b) sb += v;
  return sa / a.n + sb / b.n;
}

std::vector<double> chamfer_matrix(const std::vector<ChamferCloud>& a, const std::vector<ChamferCloud>& b, bool same_set,
                                   Progress* progress) {
  return pairwise_matrix(int(a.size()), int(b.size()), same_set, [&](int i, int j) { return chamfer(a[i], b[j]); },
                         progress);
}

}  // namespace genudc
