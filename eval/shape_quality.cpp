#include "shape_quality.h"

#include <algorithm>
#include <array>
#include <limits>

#include "eval/chamfer.h"
#include "udc/components.h"

namespace genudc {

namespace {

using Mat3i = std::array<std::array<int, 3>, 3>;

// The 24 signed permutation matrices with determinant +1.
std::vector<Mat3i> proper_axis_rotations() {
  static const int perms[6][3] = {{0, 1, 2}, {0, 2, 1}, {1, 0, 2}, {1, 2, 0}, {2, 0, 1}, {2, 1, 0}};
  static const int parity[6] = {1, -1, -1, 1, 1, -1};
  std::vector<Mat3i> out;
  for (int p = 0; p < 6; ++p)
    for (int s = 0; s < 8; ++s) {
      const int sign[3] = {s & 1 ? -1 : 1, s & 2 ? -1 : 1, s & 4 ? -1 : 1};
      if (parity[p] * sign[0] * sign[1] * sign[2] != 1) continue;
      Mat3i r{};
      for (int row = 0; row < 3; ++row) r[size_t(row)][size_t(perms[p][row])] = sign[row];
      out.push_back(r);
    }
  return out;
}

PointCloud subsample(const PointCloud& pc, size_t n) {
  if (pc.size() <= n) return pc;
  PointCloud out;
  for (size_t i = 0; i < n; ++i) out.push_back(pc[i * pc.size() / n]);
  return out;
}

PointCloud rotate(const PointCloud& pc, const Mat3i& r) {
  PointCloud out(pc.size());
  for (size_t i = 0; i < pc.size(); ++i)
    for (int a = 0; a < 3; ++a)
      out[i][size_t(a)] = float(r[size_t(a)][0]) * pc[i][0] + float(r[size_t(a)][1]) * pc[i][1] + float(r[size_t(a)][2]) * pc[i][2];
  return out;
}

}  // namespace

Cleanliness cleanliness(const std::vector<TriMesh>& meshes) {
  Cleanliness c;
  for (const TriMesh& m : meshes) c.small_area_fraction.push_back(mesh_components(m).small_area_fraction(kSmallPieceRelative));
  if (meshes.empty()) return c;
  std::vector<double> s = c.small_area_fraction;
  std::sort(s.begin(), s.end());
  c.median = s[s.size() / 2];
  double sum = 0;
  int clean = 0;
  for (double v : s) {
    sum += v;
    clean += v <= 0.01;
  }
  c.mean = sum / double(s.size());
  c.share_at_most_1pct = double(clean) / double(s.size());
  return c;
}

double upright_fraction(const std::vector<PointCloud>& gen, const std::vector<PointCloud>& ref, int up_axis,
                        std::vector<int>* up_of) {
  const std::vector<Mat3i> rots = proper_axis_rotations();
  std::vector<ChamferCloud> refs;
  for (const PointCloud& r : ref) refs.push_back(chamfer_prepare(subsample(r, 512)));
  std::vector<int> up(gen.size(), -1);
#pragma omp parallel for schedule(dynamic)
  for (long long i = 0; i < (long long)gen.size(); ++i) {
    const PointCloud g = subsample(gen[size_t(i)], 512);
    double best = std::numeric_limits<double>::infinity();
    for (const Mat3i& r : rots) {
      const ChamferCloud rg = chamfer_prepare(rotate(g, r));
      double nearest = std::numeric_limits<double>::infinity();
      for (const ChamferCloud& f : refs) nearest = std::min(nearest, chamfer(rg, f));
      if (nearest < best) {
        best = nearest;
        // The shape's direction that r maps onto +up: row up_axis of r, +-e_a.
        for (int a = 0; a < 3; ++a)
          if (r[size_t(up_axis)][size_t(a)] != 0) up[size_t(i)] = 2 * a + (r[size_t(up_axis)][size_t(a)] < 0);
      }
    }
  }
  int upright = 0;
  for (int u : up) upright += u == 2 * up_axis;
  if (up_of) *up_of = up;
  return gen.empty() ? 0.0 : double(upright) / double(gen.size());
}

}  // namespace genudc
