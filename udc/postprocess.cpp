#include "postprocess.h"

namespace genudc {

namespace {

// Flag and face-count lookups with everything outside the grid (and every non-inner edge) = 0.
struct FlagGrid {
  UdcGrid& g;
  std::vector<uint8_t> count;  // (3, X, X, X): count of the face perpendicular to p with min corner n

  uint8_t flag(int c, const int n[3]) const {
    return g.inner_edge(c, n[0], n[1], n[2]) ? g.F[g.at(c, n[0], n[1], n[2])] : 0;
  }
  void recount() {
    const int X = g.X;
    count.assign(3 * g.cells(), 0);
    for (int p = 0; p < 3; ++p) {
      const int s = (p + 1) % 3, t = (p + 2) % 3;
      for (int i = 0; i < X; ++i)
        for (int j = 0; j < X; ++j)
          for (int k = 0; k < X; ++k) {
            int n[3] = {i, j, k};
            int v = flag(s, n) + flag(t, n);
            n[t] += 1;
            v += flag(s, n);
            n[t] -= 1;
            n[s] += 1;
            v += flag(t, n);
            count[g.at(p, i, j, k)] = uint8_t(v);
          }
    }
  }
  int face_count(int p, const int n[3]) const {
    for (int a = 0; a < 3; ++a)
      if (n[a] < 0 || n[a] >= g.X) return 0;
    return count[g.at(p, n[0], n[1], n[2])];
  }
  // Number of open sides of edge (c, n): faces containing it whose count is 1.
  int open_sides(int c, const int n[3]) const {
    const int u = (c + 1) % 3, w = (c + 2) % 3;
    int m[3] = {n[0], n[1], n[2]};
    int open = (face_count(u, m) == 1) + (face_count(w, m) == 1);
    m[w] -= 1;
    open += face_count(u, m) == 1;
    m[w] += 1;
    m[u] -= 1;
    open += face_count(w, m) == 1;
    return open;
  }
  // Inner edges with the given flag and open_sides >= threshold, as flat indices into F.
  std::vector<size_t> select(uint8_t flagged, int threshold) const {
    std::vector<size_t> out;
    const int X = g.X;
    for (int c = 0; c < 3; ++c)
      for (int i = 0; i < X; ++i)
        for (int j = 0; j < X; ++j)
          for (int k = 0; k < X; ++k) {
            const int n[3] = {i, j, k};
            if (!g.inner_edge(c, i, j, k) || g.F[g.at(c, i, j, k)] != flagged) continue;
            if (open_sides(c, n) >= threshold) out.push_back(g.at(c, i, j, k));
          }
    return out;
  }
};

}  // namespace

PostprocessStats postprocess_flags(UdcGrid& grid) {
  PostprocessStats st;
  FlagGrid fg{grid, {}};
  for (int pass = 0; pass < 2; ++pass) {  // A: dangling quads
    fg.recount();
    for (size_t e : fg.select(1, 3)) {
      grid.F[e] = 0;
      ++st.removed;
    }
  }
  const std::vector<uint8_t> before = grid.F;  // B: hole filling
  fg.recount();
  for (size_t e : fg.select(0, 2)) grid.F[e] = 1;
  fg.recount();
  for (size_t e : fg.select(1, 2)) grid.F[e] = 0;
  for (size_t e = 0; e < grid.F.size(); ++e) {
    st.added += grid.F[e] && !before[e];
    grid.F[e] |= before[e];
  }
  return st;
}

}  // namespace genudc
