#include "surface_metrics.h"

#include <algorithm>
#include <cmath>
#include <memory>
#include <numeric>

#include "surface_sample.h"
#include "tensor/rng.h"

namespace genudc {

namespace {

// Unit normal of every face by its winding; zero for a face of zero area.
std::vector<Vec3d> face_normals(const TriMesh& m) {
  std::vector<Vec3d> n(m.faces.size(), Vec3d{0, 0, 0});
  for (size_t f = 0; f < m.faces.size(); ++f) {
    const Vec3d& a = m.vertices[size_t(m.faces[f][0])];
    const Vec3d& b = m.vertices[size_t(m.faces[f][1])];
    const Vec3d& c = m.vertices[size_t(m.faces[f][2])];
    const double u[3] = {b[0] - a[0], b[1] - a[1], b[2] - a[2]}, v[3] = {c[0] - a[0], c[1] - a[1], c[2] - a[2]};
    const Vec3d x{u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0]};
    const double len = std::sqrt(x[0] * x[0] + x[1] * x[1] + x[2] * x[2]);
    if (len > 0 && std::isfinite(len)) n[f] = {x[0] / len, x[1] / len, x[2] / len};
  }
  return n;
}

bool has_normal(const Vec3d& n) { return n[0] != 0 || n[1] != 0 || n[2] != 0; }

// The faces of `m` that have a normal, for the normal lookups: a closest point that lies on a
// zero-area face (on the edge of a real face, in practice) takes the normal of the closest real face,
// as NDC's nearest sample does (zero-area faces get no samples). Null when every face has a normal.
struct RealFaces {
  TriMesh real;                        // sd refers to it
  std::unique_ptr<SurfaceDistance> sd;
  std::vector<int32_t> index;  // face of `sd` -> face of m
  RealFaces(const RealFaces&) = delete;  // sd refers to `real`
  RealFaces& operator=(const RealFaces&) = delete;
  RealFaces(const TriMesh& m, const std::vector<Vec3d>& n) {
    real.vertices = m.vertices;
    real.source = m.source;
    for (size_t f = 0; f < m.faces.size(); ++f)
      if (has_normal(n[f])) real.faces.push_back(m.faces[f]), index.push_back(int32_t(f));
    if (real.faces.size() < m.faces.size() && !real.faces.empty()) sd = std::make_unique<SurfaceDistance>(real);
  }
};

struct Direction {
  double l1 = 0, l2 = 0, nc = 0, nc_oriented = 0;
  int64_t skipped = 0;
  std::vector<double> within;  // share of samples below each threshold
  NcBreakdown bins;
};

int distance_bin(double d, const std::vector<double>& thresholds) {
  int b = 0;
  while (b < int(thresholds.size()) && d >= thresholds[size_t(b)]) ++b;
  return b;
}

int cos_bin(double c) {
  int b = 0;
  while (b < kNcCosBins - 1 && c >= kNcCosEdges[b]) ++b;
  return b;
}

// Samples `pts` (on faces `face` of `from`, normals `nf`) against the surface `sd` of `to` (normals `nt`,
// faces with a normal `real`): distances to the whole surface, normals of the closest real face.
Direction one_direction(const std::vector<Vec3f>& pts, const std::vector<int>& face, const std::vector<Vec3d>& nf,
                        const SurfaceDistance& sd, const std::vector<Vec3d>& nt, const RealFaces& real,
                        const std::vector<double>& thresholds) {
  const int64_t n = int64_t(pts.size());
  std::vector<double> d2(static_cast<size_t>(n));
  std::vector<int32_t> g(static_cast<size_t>(n));
#pragma omp parallel for schedule(static)
  for (int64_t i = 0; i < n; ++i) {
    const Vec3f& p = pts[size_t(i)];
    d2[size_t(i)] = sd.closest_face({p[0], p[1], p[2]}, &g[size_t(i)]);
    int32_t h = -1;
    if (real.sd && g[size_t(i)] >= 0 && !has_normal(nt[size_t(g[size_t(i)])])) {
      real.sd->closest_face({p[0], p[1], p[2]}, &h);
      g[size_t(i)] = h >= 0 ? real.index[size_t(h)] : g[size_t(i)];
    }
  }
  Direction r;
  r.within.assign(thresholds.size(), 0.0);
  r.bins.distance_bins = int(thresholds.size()) + 1;
  r.bins.share.assign(size_t(r.bins.distance_bins * kNcCosBins), 0.0);
  r.bins.loss = r.bins.share;
  double s1 = 0, s2 = 0, sc = 0, so = 0;
  for (int64_t i = 0; i < n; ++i) {
    const double v = d2[size_t(i)], d = std::sqrt(v);
    s1 += d;
    s2 += v;
    for (size_t t = 0; t < thresholds.size(); ++t) r.within[t] += d < thresholds[t] ? 1.0 : 0.0;
    const Vec3d& a = nf[size_t(face[size_t(i)])];
    const Vec3d b = g[size_t(i)] >= 0 ? nt[size_t(g[size_t(i)])] : Vec3d{0, 0, 0};
    const size_t bin = size_t(distance_bin(d, thresholds) * kNcCosBins);
    if (b[0] == 0 && b[1] == 0 && b[2] == 0) {
      ++r.skipped;
      r.bins.share[bin] += 1;
      continue;
    }
    const double c = a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
    sc += std::fabs(c);
    so += c;
    r.bins.share[bin + size_t(cos_bin(std::fabs(c)))] += 1;
    r.bins.loss[bin + size_t(cos_bin(std::fabs(c)))] += 1 - std::fabs(c);
  }
  const double nn = double(std::max<int64_t>(n, 1)), nk = double(std::max<int64_t>(n - r.skipped, 1));
  r.l1 = s1 / nn;
  r.l2 = s2 / nn;
  r.nc = sc / nk;
  r.nc_oriented = so / nk;
  for (double& w : r.within) w /= nn;
  for (double& w : r.bins.share) w /= nn;
  for (double& w : r.bins.loss) w /= 2 * nk;
  return r;
}

struct DisjointSets {
  std::vector<size_t> parent;
  explicit DisjointSets(size_t n) : parent(n) { std::iota(parent.begin(), parent.end(), size_t(0)); }
  size_t find(size_t x) {
    while (parent[x] != x) x = parent[x] = parent[parent[x]];
    return x;
  }
  void unite(size_t a, size_t b) {
    a = find(a), b = find(b);
    if (a != b) parent[std::max(a, b)] = std::min(a, b);
  }
};

}  // namespace

SurfaceComparison compare_surfaces(const TriMesh& a, const TriMesh& b, int n, uint64_t seed,
                                   const std::vector<double>& thresholds, double edge_unit) {
  Rng ra(seed), rb(seed + 1);
  std::vector<int> fa, fb;
  const std::vector<Vec3f> pa = sample_surface(a, n, ra, &fa), pb = sample_surface(b, n, rb, &fb);
  const SurfaceDistance sa(a), sb(b);
  const std::vector<Vec3d> na = face_normals(a), nb = face_normals(b);
  const RealFaces ra_faces(a, na), rb_faces(b, nb);
  const Direction ab = one_direction(pa, fa, na, sb, nb, rb_faces, thresholds);
  const Direction ba = one_direction(pb, fb, nb, sa, na, ra_faces, thresholds);
  SurfaceComparison r;
  r.chamfer.l1_ab = ab.l1, r.chamfer.l2_ab = ab.l2, r.chamfer.l1_ba = ba.l1, r.chamfer.l2_ba = ba.l2;
  r.nc_ab = ab.nc, r.nc_ba = ba.nc;
  r.nc_oriented_ab = ab.nc_oriented, r.nc_oriented_ba = ba.nc_oriented;
  r.skipped = ab.skipped + ba.skipped;
  r.nc_ab_bins = ab.bins, r.nc_ba_bins = ba.bins;
  for (size_t t = 0; t < thresholds.size(); ++t) {
    FScore s;
    s.threshold = thresholds[t];
    s.recall = ab.within[t];     // reference samples the other mesh covers
    s.precision = ba.within[t];  // samples of the other mesh near the reference
    r.fscore.push_back(s);
  }
  if (edge_unit > 0) {
    auto with_normals = [](const std::vector<Vec3f>& p, const std::vector<int>& f, const std::vector<Vec3d>& nf,
                           std::vector<Vec3d>& pd, std::vector<Vec3d>& nd) {
      for (size_t i = 0; i < p.size(); ++i) {
        pd.push_back({p[i][0], p[i][1], p[i][2]});
        nd.push_back(nf[size_t(f[i])]);
      }
    };
    std::vector<Vec3d> pad, nad, pbd, nbd;
    with_normals(pa, fa, na, pad, nad);
    with_normals(pb, fb, nb, pbd, nbd);
    r.edges = compare_sharp_edges(pad, nad, pbd, nbd, edge_unit);
  }
  return r;
}

MeshQuality mesh_quality(const TriMesh& m) {
  MeshQuality q;
  const size_t nf = m.faces.size();
  auto valid = [&](size_t f) {
    const Tri& t = m.faces[f];
    return t[0] != t[1] && t[1] != t[2] && t[0] != t[2];
  };
  struct HalfEdge {
    uint64_t key;  // min << 32 | max
    uint32_t face;
    bool forward;  // traversed from the smaller index to the larger
  };
  std::vector<HalfEdge> he;
  he.reserve(3 * nf);
  for (size_t f = 0; f < nf; ++f) {
    if (!valid(f)) continue;
    for (int e = 0; e < 3; ++e) {
      const uint32_t a = uint32_t(m.faces[f][e]), b = uint32_t(m.faces[f][(e + 1) % 3]);
      he.push_back({(uint64_t(std::min(a, b)) << 32) | std::max(a, b), uint32_t(f), a < b});
    }
  }
  std::sort(he.begin(), he.end(), [](const HalfEdge& x, const HalfEdge& y) {
    return x.key != y.key ? x.key < y.key : x.face < y.face;
  });
  // Corners (face, slot) around one vertex are in one fan when their faces share an edge at it.
  DisjointSets corners(3 * nf);
  auto corner = [&](uint32_t f, uint32_t v) {
    const Tri& t = m.faces[f];
    return size_t(3) * f + size_t(t[0] == int32_t(v) ? 0 : t[1] == int32_t(v) ? 1 : 2);
  };
  for (size_t s = 0; s < he.size();) {
    size_t e = s;
    while (e < he.size() && he[e].key == he[s].key) ++e;
    ++q.edges;
    const size_t k = e - s;
    if (k == 1) ++q.boundary_edges;
    if (k >= 3) ++q.non_manifold_edges;
    if (k == 2 && he[s].forward == he[s + 1].forward) ++q.inconsistent_edges;
    const uint32_t lo = uint32_t(he[s].key >> 32), hi = uint32_t(he[s].key & 0xffffffffu);
    for (size_t x = s + 1; x < e; ++x) {
      corners.unite(corner(he[s].face, lo), corner(he[x].face, lo));
      corners.unite(corner(he[s].face, hi), corner(he[x].face, hi));
    }
    s = e;
  }
  // Fans per vertex: distinct corner roots.
  std::vector<std::pair<int32_t, size_t>> vr;  // (vertex, corner root)
  vr.reserve(3 * nf);
  DisjointSets verts(m.vertices.size());
  for (size_t f = 0; f < nf; ++f) {
    if (!valid(f)) continue;
    for (int c = 0; c < 3; ++c) vr.emplace_back(m.faces[f][c], corners.find(3 * f + size_t(c)));
    verts.unite(size_t(m.faces[f][0]), size_t(m.faces[f][1]));
    verts.unite(size_t(m.faces[f][0]), size_t(m.faces[f][2]));
  }
  std::sort(vr.begin(), vr.end());
  vr.erase(std::unique(vr.begin(), vr.end()), vr.end());
  for (size_t s = 0; s < vr.size();) {
    size_t e = s;
    while (e < vr.size() && vr[e].first == vr[s].first) ++e;
    if (e - s > 1) ++q.non_manifold_vertices;
    s = e;
  }
  std::vector<size_t> roots;
  for (size_t f = 0; f < nf; ++f)
    if (valid(f)) roots.push_back(verts.find(size_t(m.faces[f][0])));
  std::sort(roots.begin(), roots.end());
  q.components = int64_t(std::unique(roots.begin(), roots.end()) - roots.begin());
  return q;
}

}  // namespace genudc
