#include "toy_grids.h"

#include <algorithm>
#include <stdexcept>

#include "tensor/rng.h"

namespace genudc {

UdcGrid box_grid(int X, const std::array<int, 3>& lo, const std::array<int, 3>& hi, const std::string& name) {
  for (int a = 0; a < 3; ++a)
    if (lo[a] < 0 || lo[a] >= hi[a] || hi[a] > X - 1) throw std::invalid_argument("box_grid: bad box bounds");
  const int64_t n = X, n3 = n * n * n;
  UdcGrid g = make_empty_grid(X);
  g.name = name;
  // Node p is inside when lo < p <= hi on every axis: the surface passes through the centres of the
  // cubes lo .. hi, between the nodes lo and lo + 1 (and hi and hi + 1).
  auto inside = [&](const int64_t p[3]) {
    for (int a = 0; a < 3; ++a)
      if (p[a] <= lo[a] || p[a] > hi[a]) return false;
    return true;
  };
  for (int c = 0; c < 3; ++c)
    for (int64_t i = 0; i < n; ++i)
      for (int64_t j = 0; j < n; ++j)
        for (int64_t k = 0; k < n; ++k) {
          const int64_t p[3] = {i, j, k};
          if (p[(c + 1) % 3] < 1 || p[(c + 2) % 3] < 1) continue;  // not an inner edge
          int64_t q[3] = {i, j, k};
          q[c] += 1;
          if (inside(p) != inside(q)) g.F[size_t(c * n3 + (i * n + j) * n + k)] = 1;
        }
  return g;
}

std::vector<UdcGrid> random_box_grids(int X, int count, uint64_t seed) {
  if (X < 6) throw std::invalid_argument("random_box_grids: X must be >= 6");
  Rng rng(seed);
  std::vector<UdcGrid> out;
  for (int s = 0; s < count; ++s) {
    std::array<int, 3> lo{}, hi{};
    for (int a = 0; a < 3; ++a) {
      lo[a] = 1 + int(rng.below(uint64_t(X / 3)));
      hi[a] = std::min(lo[a] + 2 + int(rng.below(uint64_t(X / 2))), X - 2);
    }
    out.push_back(box_grid(X, lo, hi, "box" + std::to_string(s)));
  }
  return out;
}

}  // namespace genudc
