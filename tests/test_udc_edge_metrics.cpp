// Sharp-edge metrics (udc/edge_metrics.h, NDC's ECD / EF1) and the kd-tree they use (udc/point_tree.h).
#include <catch2/catch.hpp>
#include <cmath>

#include "tensor/rng.h"
#include "udc/edge_metrics.h"
#include "udc/point_tree.h"
#include "udc/roundtrip.h"

using namespace genudc;

namespace {

double d2(const Vec3d& a, const Vec3d& b) {
  return (a[0] - b[0]) * (a[0] - b[0]) + (a[1] - b[1]) * (a[1] - b[1]) + (a[2] - b[2]) * (a[2] - b[2]);
}

// n points on the surface of the unit cube [0,1]^3 with their face normals (a sharp edge every 90 degrees).
void cube_samples(int n, uint64_t seed, std::vector<Vec3d>& p, std::vector<Vec3d>& nrm) {
  Rng rng(seed);
  for (int i = 0; i < n; ++i) {
    const int face = int(rng.uniform() * 6) % 6, axis = face / 2;
    Vec3d x{rng.uniform(), rng.uniform(), rng.uniform()}, nn{0, 0, 0};
    x[size_t(axis)] = face % 2;
    nn[size_t(axis)] = face % 2 ? 1 : -1;
    p.push_back(x);
    nrm.push_back(nn);
  }
}

TriMesh cube_mesh() {
  TriMesh m;
  for (int c = 0; c < 8; ++c) m.vertices.push_back({double(c & 1), double((c >> 1) & 1), double((c >> 2) & 1)});
  m.faces = {{0, 2, 1}, {1, 2, 3}, {4, 5, 6}, {5, 7, 6}, {0, 1, 4}, {1, 5, 4},
             {2, 6, 3}, {3, 6, 7}, {0, 4, 2}, {2, 4, 6}, {1, 3, 5}, {3, 7, 5}};
  m.source = "<cube>";
  return m;
}

}  // namespace

TEST_CASE("point tree: nearest and radius queries equal brute force over a size sweep", "[udc][metrics]") {
  Rng rng(7);
  for (int n : {0, 1, 7, 8, 9, 17, 300, 2000}) {
    std::vector<Vec3d> pts;
    for (int i = 0; i < n; ++i) pts.push_back({rng.uniform(), rng.uniform(), std::floor(rng.uniform() * 4) / 4});
    const PointTree tree(pts);
    for (int k = 0; k < 50; ++k) {
      const Vec3d q{rng.uniform(), rng.uniform(), rng.uniform()};
      double best = INFINITY;
      for (const Vec3d& p : pts) best = std::min(best, d2(p, q));
      int32_t at = -2;
      const double got = tree.nearest(q, &at);
      INFO("n " << n << " query " << k);
      REQUIRE(got == best);
      if (n > 0) REQUIRE(d2(pts[size_t(at)], q) == best);
      const double r2 = 0.05;
      int64_t expect = 0, seen = 0;
      for (const Vec3d& p : pts) expect += d2(p, q) <= r2;
      REQUIRE_FALSE(tree.any_within(q, r2, [&](int32_t i) {
        REQUIRE(d2(pts[size_t(i)], q) <= r2);
        ++seen;
        return false;
      }));
      REQUIRE(seen == expect);
    }
  }
}

TEST_CASE("edge metrics: cube samples near the 12 edges are sharp, the face interiors are not", "[udc][metrics]") {
  std::vector<Vec3d> p, n;
  cube_samples(200000, 3, p, n);
  const double unit = std::sqrt(3.0);  // bounding-box diagonal
  const double r = kEdgeRadius * unit;
  const std::vector<uint8_t> f = sharp_edge_samples(p, n, unit);
  int64_t sharp = 0, near = 0, near_sharp = 0;
  for (size_t i = 0; i < p.size(); ++i) {
    // distance to the nearest cube edge: on a face, the second smallest distance to a face plane
    std::array<double, 3> m{};
    for (int a = 0; a < 3; ++a) m[size_t(a)] = std::min(p[i][size_t(a)], 1 - p[i][size_t(a)]);
    std::sort(m.begin(), m.end());
    if (m[1] > r) REQUIRE(f[i] == 0);  // no sample of another face within the radius
    if (m[1] < 0.2 * r) {
      ++near;
      near_sharp += f[i];
    }
    sharp += f[i];
  }
  // Close to an edge, a sample of the other face lies within r unless the sampling left a gap
  // (~2.5 expected there at this density).
  INFO("near " << near << " of them sharp " << near_sharp << ", sharp " << sharp);
  REQUIRE(double(near_sharp) > 0.85 * double(near));
  // The band of half-width r around 12 unit edges holds ~ 12 * 2 r / 6 of the samples; the outer part
  // of the band sees fewer neighbours across the edge.
  const double band = 200000.0 * 12 * 2 * r / 6;
  REQUIRE(double(sharp) > 0.4 * band);
  REQUIRE(double(sharp) < band);
}

TEST_CASE("edge metrics: the same samples give ECD 0 and EF1 1, a shift lowers EF1", "[udc][metrics]") {
  std::vector<Vec3d> p, n;
  cube_samples(30000, 5, p, n);
  const EdgeComparison same = compare_sharp_edges(p, n, p, n, std::sqrt(3.0));
  REQUIRE(same.edge_samples_a > 0);
  REQUIRE(same.ecd == 0.0);
  REQUIRE(same.f() == 1.0);
  std::vector<Vec3d> q = p;
  for (Vec3d& x : q) x[0] += 0.02;  // 0.0115 diagonals: beyond the 0.005 threshold
  const EdgeComparison shifted = compare_sharp_edges(p, n, q, n, std::sqrt(3.0));
  REQUIRE(shifted.f() < 0.9);
  REQUIRE(shifted.ecd > 0.0);
  REQUIRE(shifted.ecd <= 2 * 0.02 * 0.02 / 3.0 + 1e-12);  // each NN distance is at most the shift
}

TEST_CASE("edge metrics: a cube's round trip keeps its sharp edges", "[udc][metrics]") {
  // NDC's fixed radius needs dense samples: this round trip gives EF1 0.27 at 50k samples, 0.62 at
  // 100k, 0.93 at 200k (the floor is the sampling, not the extraction).
  const RoundTripResult r = roundtrip(cube_mesh(), 32, 100000, 2);
  INFO("ECD " << r.edge_chamfer() << " EF1 " << r.edge_f() << " edge samples " << r.surface.edges.edge_samples_a
              << " / " << r.surface.edges.edge_samples_b);
  REQUIRE(r.surface.edges.edge_samples_a > 0);
  REQUIRE(r.surface.edges.edge_samples_b > 0);
  REQUIRE(r.edge_f() > 0.5);
  REQUIRE(r.edge_chamfer() < 3e-4);
}
