#include "extract.h"

#include <algorithm>

namespace genudc {

namespace {

// Per-thread cube -> vertex map kept between calls (all zero between calls: only the used entries
// are reset), so an extraction costs nothing per unused cube.
std::vector<int32_t>& vertex_id_scratch(size_t cells) {
  static thread_local std::vector<int32_t> vid;
  if (vid.size() < cells) vid.resize(cells, 0);
  return vid;
}

double dist2(const Vec3d& a, const Vec3d& b) {
  const double x = a[0] - b[0], y = a[1] - b[1], z = a[2] - b[2];
  return x * x + y * y + z * z;
}

}  // namespace

TriMesh extract_mesh(const UdcGrid& g, const ExtractOptions& opt) {
  const int X = g.X;
  const size_t nc = g.cells();
  // vid[cube] = 1 + vertex index (0 = unused). Pass 1 marks the cubes around flagged inner edges.
  std::vector<int32_t>& vid = vertex_id_scratch(nc);
  std::vector<size_t> used;
  auto cube = [X](int i, int j, int k) { return (size_t(i) * size_t(X) + size_t(j)) * size_t(X) + size_t(k); };
  // The 4 cubes around inner edge (c, i, j, k) in cyclic order; NDC's two triangles
  // (cutils.pyx::dual_contouring_undc) are (q0, q1, q2) and (q0, q2, q3) for every axis: a fixed
  // diagonal from the (-1,-1) cube to (0,0), no shortest-diagonal test.
  auto quad = [&](int c, int i, int j, int k, size_t q[4]) {
    if (c == 0) {  // x-edge: [v(i,j-1,k-1), v(i,j,k-1), v(i,j,k)], [v(i,j-1,k-1), v(i,j,k), v(i,j-1,k)]
      q[0] = cube(i, j - 1, k - 1), q[1] = cube(i, j, k - 1), q[2] = cube(i, j, k), q[3] = cube(i, j - 1, k);
    } else if (c == 1) {  // y-edge: [v(i-1,j,k-1), v(i,j,k), v(i,j,k-1)], [v(i-1,j,k-1), v(i-1,j,k), v(i,j,k)]
      q[0] = cube(i - 1, j, k - 1), q[1] = cube(i - 1, j, k), q[2] = cube(i, j, k), q[3] = cube(i, j, k - 1);
    } else {  // z-edge: [v(i-1,j-1,k), v(i,j,k), v(i-1,j,k)], [v(i-1,j-1,k), v(i,j-1,k), v(i,j,k)]
      q[0] = cube(i - 1, j - 1, k), q[1] = cube(i, j - 1, k), q[2] = cube(i, j, k), q[3] = cube(i - 1, j, k);
    }
  };
  // Visits flagged inner edges in (c, i, j, k) order.
  auto for_each_flagged = [&](auto&& fn) {
    for (int c = 0; c < 3; ++c)
      for (int i = (c == 0 ? 0 : 1); i < X; ++i)
        for (int j = (c == 1 ? 0 : 1); j < X; ++j) {
          const uint8_t* row = &g.F[g.at(c, i, j, 0)];
          for (int k = (c == 2 ? 0 : 1); k < X; ++k)
            if (row[k]) fn(c, i, j, k);
        }
  };
  size_t q[4];
  int64_t n_quads = 0;
  for_each_flagged([&](int c, int i, int j, int k) {
    quad(c, i, j, k, q);
    for (size_t s : q)
      if (!vid[s]) {
        vid[s] = 1;
        used.push_back(s);
      }
    ++n_quads;
  });
  std::sort(used.begin(), used.end());  // vertices numbered in (i, j, k) order
  TriMesh m;
  m.source = g.source;
  m.vertices.resize(used.size());
  for (size_t v = 0; v < used.size(); ++v) {
    const size_t s = used[v];
    vid[s] = int32_t(v + 1);
    const int i = int(s / (size_t(X) * X)), j = int((s / size_t(X)) % size_t(X)), k = int(s % size_t(X));
    Vec3d p{i + double(g.V[s]), j + double(g.V[nc + s]), k + double(g.V[2 * nc + s])};
    m.vertices[size_t(vid[s] - 1)] = opt.grid_units ? p : g.transform.to_input(p);
  }
  m.faces.reserve(size_t(2 * n_quads));
  for_each_flagged([&](int c, int i, int j, int k) {
    quad(c, i, j, k, q);
    int32_t v[4];
    for (int t = 0; t < 4; ++t) v[t] = vid[q[t]] - 1;
    const bool alt = opt.shape_diagonal && dist2(m.vertices[size_t(v[1])], m.vertices[size_t(v[3])]) <
                                                dist2(m.vertices[size_t(v[0])], m.vertices[size_t(v[2])]);
    if (!alt) {
      m.faces.push_back({v[0], v[1], v[2]});
      m.faces.push_back({v[0], v[2], v[3]});
    } else {
      m.faces.push_back({v[0], v[1], v[3]});
      m.faces.push_back({v[1], v[2], v[3]});
    }
  });
  for (size_t s : used) vid[s] = 0;
  if (opt.orient) orient_components(m);
  return m;
}

void orient_components(TriMesh& m) {
  const size_t nf = m.faces.size();
  // Directed half-edges (a, b, face), sorted by the undirected key: faces sharing an edge are adjacent.
  struct HalfEdge {
    uint64_t key;  // min << 32 | max
    int32_t face;
    bool forward;  // a < b in the face's winding
  };
  std::vector<HalfEdge> he;
  he.reserve(3 * nf);
  for (size_t f = 0; f < nf; ++f)
    for (int e = 0; e < 3; ++e) {
      const uint32_t a = uint32_t(m.faces[f][e]), b = uint32_t(m.faces[f][(e + 1) % 3]);
      if (a == b) continue;
      he.push_back({(uint64_t(std::min(a, b)) << 32) | std::max(a, b), int32_t(f), a < b});
    }
  std::sort(he.begin(), he.end(), [](const HalfEdge& x, const HalfEdge& y) {
    return x.key != y.key ? x.key < y.key : x.face < y.face;
  });
  std::vector<std::pair<size_t, size_t>> groups;
  for (size_t s = 0; s < he.size();) {
    size_t e = s;
    while (e < he.size() && he[e].key == he[s].key) ++e;
    if (e - s == 2) groups.emplace_back(s, e);  // manifold edges only: non-manifold ones carry no order
    s = e;
  }
  // For each face, its (neighbour, same_direction) pairs.
  std::vector<std::vector<std::pair<int32_t, bool>>> adj(nf);
  for (const auto& gr : groups)
    for (size_t x = gr.first; x < gr.second; ++x)
      for (size_t y = gr.first; y < gr.second; ++y)
        if (x != y) adj[size_t(he[x].face)].emplace_back(he[y].face, he[x].forward == he[y].forward);
  // Breadth-first per component: a neighbour traversing the shared edge in the same direction is
  // flipped relative to its parent's (final) winding.
  std::vector<int8_t> flip(nf, -1);
  std::vector<int32_t> queue, comp;
  for (size_t seed = 0; seed < nf; ++seed) {
    if (flip[seed] >= 0) continue;
    flip[seed] = 0;
    queue.assign(1, int32_t(seed));
    comp.clear();
    for (size_t h = 0; h < queue.size(); ++h) {
      const int32_t f = queue[h];
      comp.push_back(f);
      for (const auto& nb : adj[size_t(f)]) {
        if (flip[size_t(nb.first)] >= 0) continue;
        flip[size_t(nb.first)] = int8_t(flip[size_t(f)] ^ (nb.second ? 1 : 0));
        queue.push_back(nb.first);
      }
    }
    // Signed volume of the component with its new winding: negative -> flip everything.
    double vol = 0;
    for (int32_t f : comp) {
      const Vec3d& a = m.vertices[size_t(m.faces[size_t(f)][0])];
      Vec3d b = m.vertices[size_t(m.faces[size_t(f)][1])];
      Vec3d c = m.vertices[size_t(m.faces[size_t(f)][2])];
      if (flip[size_t(f)]) std::swap(b, c);
      vol += a[0] * (b[1] * c[2] - b[2] * c[1]) - a[1] * (b[0] * c[2] - b[2] * c[0]) + a[2] * (b[0] * c[1] - b[1] * c[0]);
    }
    if (vol < 0)
      for (int32_t f : comp) flip[size_t(f)] ^= 1;
  }
  for (size_t f = 0; f < nf; ++f)
    if (flip[f]) std::swap(m.faces[f][1], m.faces[f][2]);
}

}  // namespace genudc
