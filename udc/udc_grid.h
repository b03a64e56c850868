// The UDC grid of one shape and the transform between the mesh's units and grid units. This header
// owns the F/V layout: every other folder (the network encoding in train/dataset.h, the symmetries in
// train/augment.h, generation in train/generate.h) refers here instead of describing it again.
//
// Grid units: node (i, j, k) sits at (i, j, k), cube (i, j, k) spans [i, i+1] x [j, j+1] x [k, k+1],
// i, j, k in [0, X). Layouts (channel first, k fastest):
//   F: (3, X, X, X) uint8, F[c, i, j, k] = 1 when the grid edge leaving node (i, j, k) along axis c is
//      crossed by the surface. Only inner edges (the 4 cubes around them exist) can be 1: for c = x,
//      i in [0, X), j, k in [1, X); the other entries are zero padding (NDC's UNDC layout).
//   V: (3, X, X, X) float32 in [0, 1], V[c, i, j, k] = position of cube (i, j, k)'s vertex along axis c,
//      relative to the cube's min corner; 0.5 for cubes without crossings.
// A cube carries a vertex iff any of its 12 edges is flagged: the x edges leaving nodes (i, j+a, k+b),
// the y edges leaving (i+a, j, k+b) and the z edges leaving (i+a, j+b, k), a, b in {0, 1} (edges past
// the array count as unflagged).
#pragma once
#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "mesh.h"

namespace genudc {

// grid = input * scale + offset (uniform scale, per-axis offset).
struct UdcTransform {
  double scale = 1.0;
  std::array<double, 3> offset{0.0, 0.0, 0.0};
  Vec3d to_grid(const Vec3d& p) const {
    return {p[0] * scale + offset[0], p[1] * scale + offset[1], p[2] * scale + offset[2]};
  }
  Vec3d to_input(const Vec3d& g) const {
    return {(g[0] - offset[0]) / scale, (g[1] - offset[1]) / scale, (g[2] - offset[2]) / scale};
  }
  bool operator==(const UdcTransform& o) const { return scale == o.scale && offset == o.offset; }
};

struct UdcGrid {
  int X = 0;
  std::vector<uint8_t> F;  // (3, X, X, X)
  std::vector<float> V;    // (3, X, X, X)
  UdcTransform transform;  // input units -> grid units
  std::string source;      // file name of the mesh it was fitted from (stored in .udc)
  std::string name;        // short name in logs and output files: a dataset file's stem, "sample_0000"; not stored

  size_t cells() const { return size_t(X) * size_t(X) * size_t(X); }
  // Flat index of (c, i, j, k) in F and V.
  size_t at(int c, int i, int j, int k) const {
    return ((size_t(c) * size_t(X) + size_t(i)) * size_t(X) + size_t(j)) * size_t(X) + size_t(k);
  }
  // Is the edge (c, i, j, k) inner (all 4 cubes around it exist)?
  bool inner_edge(int c, int i, int j, int k) const {
    const int ijk[3] = {i, j, k};
    for (int a = 0; a < 3; ++a) {
      const int lo = (a == c) ? 0 : 1;
      if (ijk[a] < lo || ijk[a] >= X) return false;
    }
    return true;
  }
  int64_t flagged_edges() const;
};

// Empty grid of resolution X: F all zero, V all 0.5.
UdcGrid make_empty_grid(int X);

// Does cube (i, j, k) carry a vertex (any of its 12 edges flagged, see the layout above)? F (3, X, X, X);
// an entry counts as flagged when > 0 (so the network's +-1 encoding of F works as well as 0 / 1).
template <class T>
bool cube_has_vertex(const T* F, int X, int i, int j, int k) {
  const size_t n3 = size_t(X) * size_t(X) * size_t(X);
  auto flag = [&](int c, int a, int b, int d) {
    return a < X && b < X && d < X && F[c * n3 + (size_t(a) * size_t(X) + size_t(b)) * size_t(X) + size_t(d)] > 0;
  };
  for (int e = 0; e < 4; ++e) {
    const int a = e & 1, b = e >> 1;
    if (flag(0, i, j + a, k + b) || flag(1, i + a, j, k + b) || flag(2, i + a, j + b, k)) return true;
  }
  return false;
}

// F from a decoder's outputs f_hat (3, X, X, X), values around -1 / +1: 1 where f_hat > threshold on
// inner edges, 0 on the padding.
std::vector<uint8_t> threshold_faces(const float* f_hat, int X, float threshold = 0.0f);
// V from a refiner's outputs v_out (3, X, X, X) in [-1, 1]: (v + 1) / 2 clamped to [0, 1] on cubes that
// carry a vertex under F, 0.5 elsewhere (as the fitter writes them).
std::vector<float> vertices_from_output(const float* v_out, const std::vector<uint8_t>& F, int X);

}  // namespace genudc
