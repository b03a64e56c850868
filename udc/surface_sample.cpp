#include "surface_sample.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace genudc {

static double tri_area(const TriMesh& m, const Tri& f) {
  const Vec3d& a = m.vertices[f[0]];
  const Vec3d& b = m.vertices[f[1]];
  const Vec3d& c = m.vertices[f[2]];
  const double u[3] = {b[0] - a[0], b[1] - a[1], b[2] - a[2]};
  const double v[3] = {c[0] - a[0], c[1] - a[1], c[2] - a[2]};
  const double x = u[1] * v[2] - u[2] * v[1], y = u[2] * v[0] - u[0] * v[2], z = u[0] * v[1] - u[1] * v[0];
  return 0.5 * std::sqrt(x * x + y * y + z * z);
}

std::vector<Vec3f> sample_surface(const TriMesh& mesh, int n, Rng& rng, std::vector<int>* face_of_point) {
  std::vector<double> cdf(mesh.faces.size());
  double total = 0;
  for (size_t i = 0; i < mesh.faces.size(); ++i) cdf[i] = (total += tri_area(mesh, mesh.faces[i]));
  if (!(total > 0)) throw std::invalid_argument(mesh.source + ": mesh has zero surface area, cannot sample points");
  std::vector<Vec3f> pts(size_t(std::max(n, 0)));
  if (face_of_point) face_of_point->assign(pts.size(), 0);
  for (size_t i = 0; i < pts.size(); ++i) {
    const double r = rng.uniform_double() * total;
    size_t f = size_t(std::upper_bound(cdf.begin(), cdf.end(), r) - cdf.begin());
    if (f >= cdf.size()) f = cdf.size() - 1;
    double s = rng.uniform_double(), t = rng.uniform_double();
    if (s + t > 1) {
      s = 1 - s;
      t = 1 - t;
    }
    const Vec3d& a = mesh.vertices[mesh.faces[f][0]];
    const Vec3d& b = mesh.vertices[mesh.faces[f][1]];
    const Vec3d& c = mesh.vertices[mesh.faces[f][2]];
    for (int k = 0; k < 3; ++k) pts[i][k] = float(a[k] + s * (b[k] - a[k]) + t * (c[k] - a[k]));
    if (face_of_point) (*face_of_point)[i] = int(f);
  }
  return pts;
}

}  // namespace genudc
