// Signed volume of a closed triangle mesh (positive for outward winding), for tests that check what
// an operation does to a solid's size.
#pragma once
#include "udc/mesh.h"

namespace udc_test {

inline double signed_volume(const genudc::TriMesh& m) {
  double v = 0;
  for (const genudc::Tri& f : m.faces) {
    const genudc::Vec3d &a = m.vertices[size_t(f[0])], &b = m.vertices[size_t(f[1])], &c = m.vertices[size_t(f[2])];
    v += (a[0] * (b[1] * c[2] - b[2] * c[1]) - a[1] * (b[0] * c[2] - b[2] * c[0]) + a[2] * (b[0] * c[1] - b[1] * c[0])) / 6;
  }
  return v;
}

}  // namespace udc_test
