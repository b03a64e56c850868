#include "udc_grid.h"

#include <algorithm>

namespace genudc {

int64_t UdcGrid::flagged_edges() const {
  int64_t n = 0;
  for (uint8_t f : F) n += f;
  return n;
}

UdcGrid make_empty_grid(int X) {
  UdcGrid g;
  g.X = X;
  g.F.assign(3 * g.cells(), 0);
  g.V.assign(3 * g.cells(), 0.5f);
  return g;
}

std::vector<uint8_t> threshold_faces(const float* f_hat, int X, float threshold) {
  UdcGrid g = make_empty_grid(X);
  for (int c = 0; c < 3; ++c)
    for (int i = 0; i < X; ++i)
      for (int j = 0; j < X; ++j)
        for (int k = 0; k < X; ++k) {
          const size_t idx = g.at(c, i, j, k);
          if (g.inner_edge(c, i, j, k)) g.F[idx] = f_hat[idx] > threshold;
        }
  return g.F;
}

std::vector<float> vertices_from_output(const float* v_out, const std::vector<uint8_t>& F, int X) {
  const size_t n3 = size_t(X) * size_t(X) * size_t(X);
  std::vector<float> V(3 * n3);
  for (int i = 0; i < X; ++i)
    for (int j = 0; j < X; ++j)
      for (int k = 0; k < X; ++k) {
        const bool used = cube_has_vertex(F.data(), X, i, j, k);
        for (size_t c = 0; c < 3; ++c) {
          const size_t idx = c * n3 + (size_t(i) * size_t(X) + size_t(j)) * size_t(X) + size_t(k);
          V[idx] = used ? std::clamp(0.5f * (v_out[idx] + 1.0f), 0.0f, 1.0f) : 0.5f;
        }
      }
  return V;
}

}  // namespace genudc
