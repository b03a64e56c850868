// Light field distance: dodecahedron geometry, per-view features, invariances of the distance.
#include <catch2/catch.hpp>
#include <cmath>
#include <set>

#include "eval/lfd.h"

using namespace genudc;

namespace {

using Mat3 = std::array<double, 9>;

Mat3 matmul(const Mat3& a, const Mat3& b) {
  Mat3 r{};
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j)
      for (int k = 0; k < 3; ++k) r[i * 3 + j] += a[i * 3 + k] * b[k * 3 + j];
  return r;
}

double max_abs_diff(const Mat3& a, const Mat3& b) {
  double m = 0;
  for (int i = 0; i < 9; ++i) m = std::max(m, std::abs(a[i] - b[i]));
  return m;
}

TriMesh transformed(const TriMesh& m, const Mat3& r, double scale, const Vec3d& t) {
  TriMesh o = m;
  for (Vec3d& v : o.vertices) {
    const Vec3d p = v;
    for (int i = 0; i < 3; ++i) v[i] = scale * (r[3 * i] * p[0] + r[3 * i + 1] * p[1] + r[3 * i + 2] * p[2]) + t[i];
  }
  return o;
}

TriMesh torus(double R, double r, int nu, int nv) {
  TriMesh m;
  for (int i = 0; i < nu; ++i)
    for (int j = 0; j < nv; ++j) {
      const double u = 2 * M_PI * i / nu, v = 2 * M_PI * j / nv;
      m.vertices.push_back({(R + r * std::cos(v)) * std::cos(u), r * std::sin(v), (R + r * std::cos(v)) * std::sin(u)});
    }
  for (int i = 0; i < nu; ++i)
    for (int j = 0; j < nv; ++j) {
      const int a = i * nv + j, b = ((i + 1) % nu) * nv + j, c = ((i + 1) % nu) * nv + (j + 1) % nv, d = i * nv + (j + 1) % nv;
      m.faces.push_back({a, b, c});
      m.faces.push_back({a, c, d});
    }
  return m;
}

// Axis-aligned boxes merged into one mesh (a crude table: top + 4 legs, or one box).
TriMesh boxes(const std::vector<std::array<double, 6>>& bs) {
  TriMesh m;
  const int q[6][4] = {{0, 1, 3, 2}, {4, 6, 7, 5}, {0, 4, 5, 1}, {2, 3, 7, 6}, {0, 2, 6, 4}, {1, 5, 7, 3}};
  for (const auto& b : bs) {
    const int base = int(m.vertices.size());
    for (int i = 0; i < 8; ++i) m.vertices.push_back({i & 1 ? b[3] : b[0], i & 2 ? b[4] : b[1], i & 4 ? b[5] : b[2]});
    for (const auto& f : q) {
      m.faces.push_back({base + f[0], base + f[1], base + f[2]});
      m.faces.push_back({base + f[0], base + f[2], base + f[3]});
    }
  }
  return m;
}

std::vector<uint8_t> ellipse_mask(int px, double ax, double ay, bool transpose = false) {
  std::vector<uint8_t> m(size_t(px) * px, 0);
  for (int y = 0; y < px; ++y)
    for (int x = 0; x < px; ++x) {
      const double u = (x + 0.5 - px / 2.0) / (px / 2.0), v = (y + 0.5 - px / 2.0) / (px / 2.0);
      if ((u * u) / (ax * ax) + (v * v) / (ay * ay) <= 1) m[transpose ? size_t(x) * px + y : size_t(y) * px + x] = 1;
    }
  return m;
}

}  // namespace

TEST_CASE("lfd: dodecahedron rotations form the order-60 group and permute the views", "[metrics][lfd]") {
  const auto& rots = lfd_dodecahedron_rotations();
  const auto& perms = lfd_rotation_permutations();
  REQUIRE(rots.size() == 60);
  REQUIRE(perms.size() == 60);
  for (size_t i = 0; i < rots.size(); ++i) {
    const Mat3& r = rots[i];
    Mat3 rt{};
    for (int a = 0; a < 3; ++a)
      for (int b = 0; b < 3; ++b) rt[a * 3 + b] = r[b * 3 + a];
    REQUIRE(max_abs_diff(matmul(r, rt), {1, 0, 0, 0, 1, 0, 0, 0, 1}) < 1e-9);
    const double det = r[0] * (r[4] * r[8] - r[5] * r[7]) - r[1] * (r[3] * r[8] - r[5] * r[6]) + r[2] * (r[3] * r[7] - r[4] * r[6]);
    REQUIRE(det == Approx(1.0));
    std::set<int> image(perms[i].begin(), perms[i].end());
    REQUIRE(image.size() == size_t(kLfdViews));
    for (size_t j = 0; j < i; ++j) REQUIRE(max_abs_diff(rots[i], rots[j]) > 1e-6);
  }
  // Closed under composition.
  for (size_t i = 0; i < rots.size(); i += 7)
    for (size_t j = 0; j < rots.size(); j += 5) {
      const Mat3 c = matmul(rots[i], rots[j]);
      bool found = false;
      for (const Mat3& r : rots) found = found || max_abs_diff(r, c) < 1e-9;
      REQUIRE(found);
    }
  // 10 view directions per light field, unit length, no two equal or opposite.
  for (int lf = 0; lf < kLfdLightFields; ++lf) {
    const std::vector<Vec3d> d = lfd_view_directions(lf);
    REQUIRE(d.size() == size_t(kLfdViews));
    for (size_t i = 0; i < d.size(); ++i) {
      REQUIRE(d[i][0] * d[i][0] + d[i][1] * d[i][1] + d[i][2] * d[i][2] == Approx(1.0));
      for (size_t j = 0; j < i; ++j) REQUIRE(std::abs(d[i][0] * d[j][0] + d[i][1] * d[j][1] + d[i][2] * d[j][2]) < 0.99);
    }
  }
}

TEST_CASE("lfd: silhouette features of discs and ellipses", "[metrics][lfd]") {
  const int px = 128;
  const ViewFeatures disc = silhouette_features(ellipse_mask(px, 0.6, 0.6), px);
  REQUIRE(disc.eccentricity == Approx(1.0).margin(0.02));
  REQUIRE(disc.circularity > 0.85f);
  for (float f : disc.fourier) REQUIRE(f < 0.02f);
  for (int n = 0; n < 3; ++n)
    for (int m = 1; m < 12; ++m) REQUIRE(disc.art[n * 12 + m - 1] < 0.02f);  // angular terms vanish
  const ViewFeatures ell = silhouette_features(ellipse_mask(px, 0.8, 0.4), px);
  REQUIRE(ell.eccentricity == Approx(0.25).margin(0.02));  // (b/a)^2 for the second moments
  REQUIRE(ell.circularity < disc.circularity);
  REQUIRE(ell.fourier[1] > 0.05f);  // the 2-fold symmetry shows in |F_2|
  // A transposed silhouette (mirror + quarter turn) has the same features.
  const ViewFeatures t = silhouette_features(ellipse_mask(px, 0.8, 0.4, true), px);
  for (int k = 0; k < kLfdArt; ++k) REQUIRE(t.art[k] == Approx(ell.art[k]).margin(2e-3));
  for (int k = 0; k < kLfdFourier; ++k) REQUIRE(t.fourier[k] == Approx(ell.fourier[k]).margin(5e-3));
  REQUIRE(t.eccentricity == Approx(ell.eccentricity).margin(1e-4));
  REQUIRE(t.circularity == Approx(ell.circularity).margin(1e-3));
  const ViewFeatures none = silhouette_features(std::vector<uint8_t>(size_t(px) * px, 0), px);
  REQUIRE(none.circularity == 0);
  REQUIRE(none.art[0] == 0);
}

TEST_CASE("lfd: invariant to rotation, scale and translation; positive between shapes", "[metrics][lfd]") {
  LfdOptions opt;
  opt.image_px = 128;
  const TriMesh ring = torus(1.0, 0.3, 40, 16);
  const TriMesh table = boxes({{-1, 0.8, -0.6, 1, 1, 0.6},
                               {-0.9, -1, -0.5, -0.75, 0.8, -0.35},
                               {0.75, -1, -0.5, 0.9, 0.8, -0.35},
                               {-0.9, -1, 0.35, -0.75, 0.8, 0.5},
                               {0.75, -1, 0.35, 0.9, 0.8, 0.5}});
  const TriMesh slab = boxes({{-1, -0.2, -0.5, 1, 0.2, 0.5}});
  const Mat3 sym = lfd_dodecahedron_rotations()[17];  // maps the camera set onto itself
  const double c = std::cos(0.5), s = std::sin(0.5);
  const Mat3 arbitrary = matmul(Mat3{c, -s, 0, s, c, 0, 0, 0, 1}, Mat3{1, 0, 0, 0, c, -s, 0, s, c});
  const LfdDescriptor dt = lfd_descriptor(table, opt);
  const LfdDescriptor dt_sym = lfd_descriptor(transformed(table, sym, 3.0, {1, -2, 0.5}), opt);
  const LfdDescriptor dt_arb = lfd_descriptor(transformed(table, arbitrary, 0.4, {0.2, 0, 0}), opt);
  const LfdDescriptor dr = lfd_descriptor(ring, opt), ds = lfd_descriptor(slab, opt);
  const double self = lfd_distance(dt, dt), same_sym = lfd_distance(dt, dt_sym), same_arb = lfd_distance(dt, dt_arb);
  const double to_ring = lfd_distance(dt, dr), to_slab = lfd_distance(dt, ds), ring_slab = lfd_distance(dr, ds);
  INFO("self " << self << " sym-rotated " << same_sym << " arbitrary-rotated " << same_arb << " table-ring " << to_ring
               << " table-slab " << to_slab << " ring-slab " << ring_slab);
  REQUIRE(self == 0);
  REQUIRE(to_ring > 0);
  REQUIRE(to_slab > 0);
  REQUIRE(ring_slab > 0);
  const double different = std::min({to_ring, to_slab, ring_slab});
  REQUIRE(same_sym < 0.1 * different);  // only pixelisation differs
  // An arbitrary rotation is only approximated by the 10 x 60 camera alignments (docs/eval.md), but
  // the rotated table stays far closer to the table than any other shape is.
  REQUIRE(same_arb < 0.2 * std::min(to_ring, to_slab));
  REQUIRE(lfd_distance(dr, dt) == to_ring);  // symmetric
  // Same mesh, same numbers (deterministic rendering and features), in parallel too.
  const std::vector<LfdDescriptor> batch = lfd_descriptors({table, ring}, opt);
  REQUIRE(batch[0].q == dt.q);
  REQUIRE(batch[1].q == dr.q);
}
