#include "surface_distance.h"

#include <algorithm>
#include <cmath>
#include <numeric>

#include "tensor/rng.h"

namespace genudc {

namespace {

Vec3d sub(const Vec3d& a, const Vec3d& b) { return {a[0] - b[0], a[1] - b[1], a[2] - b[2]}; }
double dot(const Vec3d& a, const Vec3d& b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }

// The point of triangle (a, b, c) closest to p, by Voronoi regions (Ericson, Real-Time Collision
// Detection 5.1.5); its barycentric weights into w.
Vec3d closest_point(const Vec3d& p, const Vec3d& a, const Vec3d& b, const Vec3d& c, std::array<double, 3>& w) {
  const Vec3d ab = sub(b, a), ac = sub(c, a), ap = sub(p, a);
  const double d1 = dot(ab, ap), d2 = dot(ac, ap);
  if (d1 <= 0 && d2 <= 0) return w = {1, 0, 0}, a;
  const Vec3d bp = sub(p, b);
  const double d3 = dot(ab, bp), d4 = dot(ac, bp);
  if (d3 >= 0 && d4 <= d3) return w = {0, 1, 0}, b;
  const double vc = d1 * d4 - d3 * d2;
  if (vc <= 0 && d1 >= 0 && d3 <= 0) {
    const double v = d1 / (d1 - d3);
    w = {1 - v, v, 0};
    return {a[0] + v * ab[0], a[1] + v * ab[1], a[2] + v * ab[2]};
  }
  const Vec3d cp = sub(p, c);
  const double d5 = dot(ab, cp), d6 = dot(ac, cp);
  if (d6 >= 0 && d5 <= d6) return w = {0, 0, 1}, c;
  const double vb = d5 * d2 - d1 * d6;
  if (vb <= 0 && d2 >= 0 && d6 <= 0) {
    const double t = d2 / (d2 - d6);
    w = {1 - t, 0, t};
    return {a[0] + t * ac[0], a[1] + t * ac[1], a[2] + t * ac[2]};
  }
  const double va = d3 * d6 - d5 * d4;
  if (va <= 0 && (d4 - d3) >= 0 && (d5 - d6) >= 0) {
    const double t = (d4 - d3) / ((d4 - d3) + (d5 - d6));
    w = {0, 1 - t, t};
    return {b[0] + t * (c[0] - b[0]), b[1] + t * (c[1] - b[1]), b[2] + t * (c[2] - b[2])};
  }
  const double den = va + vb + vc;
  if (!(std::fabs(den) > 0)) {  // degenerate triangle: the nearest corner
    const double da = dot(ap, ap), db = dot(bp, bp), dc = dot(cp, cp);
    if (da <= db && da <= dc) return w = {1, 0, 0}, a;
    if (db <= dc) return w = {0, 1, 0}, b;
    return w = {0, 0, 1}, c;
  }
  const double v = vb / den, t = vc / den;
  w = {1 - v - t, v, t};
  return {a[0] + ab[0] * v + ac[0] * t, a[1] + ab[1] * v + ac[1] * t, a[2] + ab[2] * v + ac[2] * t};
}

}  // namespace

std::array<double, 3> closest_point_barycentric(const Vec3d& p, const Vec3d& a, const Vec3d& b, const Vec3d& c) {
  std::array<double, 3> w;
  closest_point(p, a, b, c, w);
  return w;
}

namespace {

struct Box {
  Vec3d lo{INFINITY, INFINITY, INFINITY}, hi{-INFINITY, -INFINITY, -INFINITY};
  void grow(const Vec3d& p) {
    for (int a = 0; a < 3; ++a) {
      lo[a] = std::min(lo[a], p[a]);
      hi[a] = std::max(hi[a], p[a]);
    }
  }
  void grow(const Box& b) {
    grow(b.lo);
    grow(b.hi);
  }
  double dist2(const Vec3d& p) const {
    double d = 0;
    for (int a = 0; a < 3; ++a) {
      const double e = std::max({lo[a] - p[a], 0.0, p[a] - hi[a]});
      d += e * e;
    }
    return d;
  }
};

// Squared distance from p to triangle (a, b, c).
double point_triangle_dist2(const Vec3d& p, const Vec3d& a, const Vec3d& b, const Vec3d& c) {
  std::array<double, 3> w;
  const Vec3d d = sub(p, closest_point(p, a, b, c, w));
  return dot(d, d);
}

}  // namespace

struct SurfaceDistance::Impl {
  const TriMesh& mesh;
  struct Node {
    Box box;
    int32_t left = -1, right = -1;  // children, or -1 for a leaf
    int32_t begin = 0, end = 0;     // leaf: range in order
  };
  std::vector<Node> nodes;
  std::vector<int32_t> order;  // triangle ids, grouped by leaf
  std::vector<Vec3d> centroid;
  std::vector<Box> tri_box;

  explicit Impl(const TriMesh& m) : mesh(m) {
    const size_t nf = m.faces.size();
    order.resize(nf);
    std::iota(order.begin(), order.end(), 0);
    centroid.resize(nf);
    tri_box.resize(nf);
    for (size_t f = 0; f < nf; ++f) {
      for (int c = 0; c < 3; ++c) tri_box[f].grow(m.vertices[size_t(m.faces[f][c])]);
      for (int a = 0; a < 3; ++a) centroid[f][a] = 0.5 * (tri_box[f].lo[a] + tri_box[f].hi[a]);
    }
    nodes.reserve(2 * nf / 4 + 2);
    if (nf) build(0, int32_t(nf));
  }

  int32_t build(int32_t b, int32_t e) {
    const int32_t id = int32_t(nodes.size());
    nodes.emplace_back();
    Box box, cbox;
    for (int32_t i = b; i < e; ++i) {
      box.grow(tri_box[size_t(order[size_t(i)])]);
      cbox.grow(centroid[size_t(order[size_t(i)])]);
    }
    nodes[size_t(id)].box = box;
    if (e - b <= 4) {
      nodes[size_t(id)].begin = b;
      nodes[size_t(id)].end = e;
      return id;
    }
    int axis = 0;
    for (int a = 1; a < 3; ++a)
      if (cbox.hi[a] - cbox.lo[a] > cbox.hi[axis] - cbox.lo[axis]) axis = a;
    const int32_t mid = b + (e - b) / 2;
    std::nth_element(order.begin() + b, order.begin() + mid, order.begin() + e,
                     [&](int32_t x, int32_t y) { return centroid[size_t(x)][axis] < centroid[size_t(y)][axis]; });
    const int32_t l = build(b, mid);
    const int32_t r = build(mid, e);
    nodes[size_t(id)].left = l;
    nodes[size_t(id)].right = r;
    return id;
  }

  double query(const Vec3d& p, int32_t* best_face = nullptr) const {
    double best = INFINITY;
    if (best_face) *best_face = -1;
    if (nodes.empty()) return best;
    int32_t stack[128];
    int sp = 0;
    stack[sp++] = 0;
    while (sp) {
      const Node& nd = nodes[size_t(stack[--sp])];
      if (nd.box.dist2(p) >= best) continue;
      if (nd.left < 0) {
        for (int32_t i = nd.begin; i < nd.end; ++i) {
          const int32_t f = order[size_t(i)];
          const Tri& t = mesh.faces[size_t(f)];
          const double d = point_triangle_dist2(p, mesh.vertices[size_t(t[0])], mesh.vertices[size_t(t[1])],
                                                mesh.vertices[size_t(t[2])]);
          if (d < best) {
            best = d;
            if (best_face) *best_face = f;
          }
        }
        continue;
      }
      const double dl = nodes[size_t(nd.left)].box.dist2(p), dr = nodes[size_t(nd.right)].box.dist2(p);
      // Push the farther child first so the nearer one is searched first.
      if (dl < dr) {
        if (dr < best) stack[sp++] = nd.right;
        if (dl < best) stack[sp++] = nd.left;
      } else {
        if (dl < best) stack[sp++] = nd.left;
        if (dr < best) stack[sp++] = nd.right;
      }
    }
    return best;
  }
};

SurfaceDistance::SurfaceDistance(const TriMesh& mesh) : impl_(std::make_unique<Impl>(mesh)) {}
SurfaceDistance::~SurfaceDistance() = default;
double SurfaceDistance::distance_squared(const Vec3d& p) const { return impl_->query(p); }
double SurfaceDistance::closest_face(const Vec3d& p, int32_t* face) const { return impl_->query(p, face); }

namespace {

// Mean distance and mean squared distance of points to a surface.
std::pair<double, double> mean_distances(const std::vector<Vec3f>& pts, const SurfaceDistance& sd) {
  const int64_t n = int64_t(pts.size());
  std::vector<double> d2(static_cast<size_t>(n));
#pragma omp parallel for schedule(static)
  for (int64_t i = 0; i < n; ++i) {
    const Vec3f& p = pts[size_t(i)];
    d2[size_t(i)] = sd.distance_squared({p[0], p[1], p[2]});
  }
  double s1 = 0, s2 = 0;
  for (double v : d2) {
    s1 += std::sqrt(v);
    s2 += v;
  }
  return {s1 / double(std::max<int64_t>(n, 1)), s2 / double(std::max<int64_t>(n, 1))};
}

}  // namespace

ChamferResult chamfer_point_to_surface(const TriMesh& a, const TriMesh& b, int n, uint64_t seed) {
  Rng ra(seed), rb(seed + 1);
  const std::vector<Vec3f> pa = sample_surface(a, n, ra), pb = sample_surface(b, n, rb);
  const SurfaceDistance sa(a), sb(b);
  ChamferResult r;
  std::tie(r.l1_ab, r.l2_ab) = mean_distances(pa, sb);
  std::tie(r.l1_ba, r.l2_ba) = mean_distances(pb, sa);
  return r;
}

}  // namespace genudc
