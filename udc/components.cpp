#include "components.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <numeric>

namespace genudc {

namespace {

// Union-find with path halving; the smaller root wins, so labels do not depend on merge order.
struct DisjointSets {
  explicit DisjointSets(size_t n) : parent(n) { std::iota(parent.begin(), parent.end(), size_t(0)); }
  size_t find(size_t a) {
    while (parent[a] != a) a = parent[a] = parent[parent[a]];
    return a;
  }
  void unite(size_t a, size_t b) {
    a = find(a);
    b = find(b);
    if (a != b) parent[std::max(a, b)] = std::min(a, b);
  }
  std::vector<size_t> parent;
};

double triangle_area(const Vec3d& a, const Vec3d& b, const Vec3d& c) {
  const Vec3d u{b[0] - a[0], b[1] - a[1], b[2] - a[2]}, v{c[0] - a[0], c[1] - a[1], c[2] - a[2]};
  const Vec3d n{u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0]};
  return 0.5 * std::sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]);
}

// The 4 cubes around inner edge (c, n) in the order of a quad's boundary: (a, b) offsets
// (-1,-1), (0,-1), (0,0), (-1,0) on the two other axes a = c+1, b = c+2.
std::array<std::array<int, 3>, 4> quad_cubes(int c, const int n[3]) {
  const int a = (c + 1) % 3, b = (c + 2) % 3;
  static const int off[4][2] = {{-1, -1}, {0, -1}, {0, 0}, {-1, 0}};
  std::array<std::array<int, 3>, 4> out{};
  for (int q = 0; q < 4; ++q) {
    out[size_t(q)] = {n[0], n[1], n[2]};
    out[size_t(q)][size_t(a)] += off[q][0];
    out[size_t(q)][size_t(b)] += off[q][1];
  }
  return out;
}

// Labels 0, 1, ... (in order of first appearance) for the present elements, element e in set root(e).
template <class Root>
std::vector<int32_t> compact_labels(size_t n, const std::vector<bool>& present, Root root, int32_t& count) {
  std::vector<int32_t> label(n, -1), id_of_root(n, -1);
  count = 0;
  for (size_t e = 0; e < n; ++e) {
    if (!present[e]) continue;
    const size_t r = root(e);
    if (id_of_root[r] < 0) id_of_root[r] = count++;
    label[e] = id_of_root[r];
  }
  return label;
}

}  // namespace

double Components::total() const { return std::accumulate(area.begin(), area.end(), 0.0); }
double Components::largest() const { return area.empty() ? 0.0 : *std::max_element(area.begin(), area.end()); }
double Components::small_area_fraction(double relative) const {
  const double t = total(), cut = relative * largest();
  if (t <= 0) return 0.0;
  double small = 0;
  for (double a : area)
    if (a < cut) small += a;
  return small / t;
}

Components grid_components(const UdcGrid& g, std::vector<int32_t>* label_out) {
  const size_t n3 = g.cells();
  DisjointSets cubes(n3);
  std::vector<bool> quad(3 * n3, false);
  auto cube_index = [&](const std::array<int, 3>& p) { return (size_t(p[0]) * size_t(g.X) + size_t(p[1])) * size_t(g.X) + size_t(p[2]); };
  for (int c = 0; c < 3; ++c)
    for (int i = 0; i < g.X; ++i)
      for (int j = 0; j < g.X; ++j)
        for (int k = 0; k < g.X; ++k) {
          if (!g.F[g.at(c, i, j, k)] || !g.inner_edge(c, i, j, k)) continue;
          quad[g.at(c, i, j, k)] = true;
          const int n[3] = {i, j, k};
          const auto q = quad_cubes(c, n);
          for (int m = 1; m < 4; ++m) cubes.unite(cube_index(q[0]), cube_index(q[size_t(m)]));
        }
  // A quad's component is that of its first cube.
  auto root_of_edge = [&](size_t e) {
    const int c = int(e / n3);
    const size_t r = e % n3;
    const int n[3] = {int(r / (size_t(g.X) * size_t(g.X))), int(r / size_t(g.X) % size_t(g.X)), int(r % size_t(g.X))};
    return cubes.find(cube_index(quad_cubes(c, n)[0]));
  };
  int32_t count = 0;
  std::vector<int32_t> label = compact_labels(3 * n3, quad, root_of_edge, count);
  Components out;
  out.area.assign(size_t(count), 0.0);
  for (size_t e = 0; e < 3 * n3; ++e) {
    if (label[e] < 0) continue;
    const int c = int(e / n3);
    const size_t r = e % n3;
    const int n[3] = {int(r / (size_t(g.X) * size_t(g.X))), int(r / size_t(g.X) % size_t(g.X)), int(r % size_t(g.X))};
    std::array<Vec3d, 4> p{};
    const auto q = quad_cubes(c, n);
    for (size_t m = 0; m < 4; ++m)
      for (int a = 0; a < 3; ++a) p[m][size_t(a)] = q[m][size_t(a)] + double(g.V[g.at(a, q[m][0], q[m][1], q[m][2])]);
    out.area[size_t(label[e])] += triangle_area(p[0], p[1], p[2]) + triangle_area(p[0], p[2], p[3]);
  }
  if (label_out) *label_out = std::move(label);
  return out;
}

Components mesh_components(const TriMesh& mesh) {
  DisjointSets verts(mesh.vertices.size());
  for (const Tri& t : mesh.faces) {
    verts.unite(size_t(t[0]), size_t(t[1]));
    verts.unite(size_t(t[0]), size_t(t[2]));
  }
  std::vector<bool> used(mesh.vertices.size(), false);
  for (const Tri& t : mesh.faces)
    for (int32_t v : t) used[size_t(v)] = true;
  int32_t count = 0;
  const std::vector<int32_t> label = compact_labels(mesh.vertices.size(), used, [&](size_t v) { return verts.find(v); }, count);
  Components out;
  out.area.assign(size_t(count), 0.0);
  for (const Tri& t : mesh.faces)
    out.area[size_t(label[size_t(t[0])])] +=
        triangle_area(mesh.vertices[size_t(t[0])], mesh.vertices[size_t(t[1])], mesh.vertices[size_t(t[2])]);
  return out;
}

int64_t remove_small_components(UdcGrid& g, double relative) {
  std::vector<int32_t> label;
  const Components comp = grid_components(g, &label);
  const double cut = relative * comp.largest();
  int64_t removed = 0;
  for (size_t e = 0; e < label.size(); ++e)
    if (label[e] >= 0 && comp.area[size_t(label[e])] < cut) {
      g.F[e] = 0;
      ++removed;
    }
  return removed;
}

}  // namespace genudc
