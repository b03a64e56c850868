// OpenMesh post-processing (udc/mesh_processing.h): smoothing, decimation, and the half-edge
// conversion of non-manifold and inconsistently oriented meshes.
#include <catch2/catch.hpp>
#include <cmath>

#include "tensor/rng.h"
#include "udc/mesh_processing.h"
#include "udc/surface_metrics.h"
#include "signed_volume.h"

using namespace genudc;

namespace {

// An n x n quad patch in z = 0 over [0, n]^2 (2 n^2 triangles, consistently oriented), z + noise
// inside when `noise` > 0.
TriMesh patch(int n, double noise, uint64_t seed) {
  Rng rng(seed);
  TriMesh m;
  for (int i = 0; i <= n; ++i)
    for (int j = 0; j <= n; ++j) {
      const bool inner = i > 0 && j > 0 && i < n && j < n;
      m.vertices.push_back({double(i), double(j), inner ? noise * (rng.uniform_double() - 0.5) : 0.0});
    }
  auto v = [n](int i, int j) { return i * (n + 1) + j; };
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j) {
      m.faces.push_back({v(i, j), v(i + 1, j), v(i + 1, j + 1)});
      m.faces.push_back({v(i, j), v(i + 1, j + 1), v(i, j + 1)});
    }
  return m;
}

double inner_z_energy(const TriMesh& m, int n) {
  double e = 0;
  for (int i = 1; i < n; ++i)
    for (int j = 1; j < n; ++j) e += m.vertices[size_t(i * (n + 1) + j)][2] * m.vertices[size_t(i * (n + 1) + j)][2];
  return e;
}

// A UV sphere of radius 1 (rings x segments, outward winding), every vertex's radius times
// 1 + noise * (uniform - 0.5).
TriMesh noisy_sphere(int rings, int segments, double noise, uint64_t seed) {
  Rng rng(seed);
  TriMesh m;
  const double pi = 3.14159265358979323846;
  auto jitter = [&] { return 1 + noise * (rng.uniform_double() - 0.5); };
  m.vertices.push_back({0, 0, jitter()});
  for (int i = 1; i < rings; ++i)
    for (int j = 0; j < segments; ++j) {
      const double th = pi * i / rings, ph = 2 * pi * j / segments, r = jitter();
      m.vertices.push_back({r * std::sin(th) * std::cos(ph), r * std::sin(th) * std::sin(ph), r * std::cos(th)});
    }
  const int south = int(m.vertices.size());
  m.vertices.push_back({0, 0, -jitter()});
  auto v = [segments](int i, int j) { return 1 + (i - 1) * segments + (j % segments); };
  for (int j = 0; j < segments; ++j) {
    m.faces.push_back({0, v(1, j), v(1, j + 1)});
    for (int i = 1; i + 1 < rings; ++i) {
      m.faces.push_back({v(i, j), v(i + 1, j), v(i + 1, j + 1)});
      m.faces.push_back({v(i, j), v(i + 1, j + 1), v(i, j + 1)});
    }
    m.faces.push_back({south, v(rings - 1, j + 1), v(rings - 1, j)});
  }
  return m;
}

// Standard deviation of the vertex radii over their mean: 0 on a perfect sphere.
double radius_spread(const TriMesh& m) {
  double s = 0, s2 = 0;
  for (const Vec3d& p : m.vertices) {
    const double r = std::sqrt(p[0] * p[0] + p[1] * p[1] + p[2] * p[2]);
    s += r;
    s2 += r * r;
  }
  const double n = double(m.vertices.size()), mean = s / n;
  return std::sqrt(std::max(0.0, s2 / n - mean * mean)) / mean;
}

}  // namespace

TEST_CASE("mesh processing: Taubin smoothing removes noise and keeps the size; Laplace shrinks", "[udc][openmesh]") {
  const TriMesh noisy = noisy_sphere(24, 48, 0.1, 5);
  const double v0 = udc_test::signed_volume(noisy), spread0 = radius_spread(noisy);
  REQUIRE(v0 > 0);
  const int iterations = 20;
  TriMesh laplace = noisy, taubin = noisy;
  smooth_mesh(laplace, iterations, Smoothing::laplace);
  const MeshProcessStats s = smooth_mesh(taubin, iterations, Smoothing::taubin);
  REQUIRE(s.split_faces == 0);
  REQUIRE(s.flipped_faces == 0);
  REQUIRE(taubin.faces == noisy.faces);
  const double lost_laplace = 1 - udc_test::signed_volume(laplace) / v0;
  const double lost_taubin = 1 - udc_test::signed_volume(taubin) / v0;
  INFO("volume lost: Laplace " << lost_laplace << ", Taubin " << lost_taubin << "; radius spread " << spread0
                               << " -> Laplace " << radius_spread(laplace) << ", Taubin " << radius_spread(taubin));
  REQUIRE(lost_laplace > 0.2);
  REQUIRE(std::abs(lost_taubin) < 0.1 * lost_laplace);
  REQUIRE(radius_spread(taubin) < 0.5 * spread0);  // and it does smooth (0.029 -> 0.0095 here)
}

TEST_CASE("mesh processing: Laplace and Taubin smoothing flatten noise and keep the boundary", "[udc][openmesh]") {
  const int n = 12;
  for (const Smoothing method : {Smoothing::laplace, Smoothing::taubin}) {
    INFO((method == Smoothing::taubin ? "taubin" : "laplace"));
    TriMesh m = patch(n, 0.4, 3);
    const TriMesh before = m;
    const MeshProcessStats s = smooth_mesh(m, 10, method);
    REQUIRE(s.split_faces == 0);
    REQUIRE(s.flipped_faces == 0);
    REQUIRE(m.faces == before.faces);
    REQUIRE(m.vertices.size() == before.vertices.size());
    // Taubin's mu step gives part of each lambda step back: slower on noise (0.13 here, Laplace < 0.1)
    REQUIRE(inner_z_energy(m, n) < (method == Smoothing::taubin ? 0.2 : 0.1) * inner_z_energy(before, n));
    for (int i = 0; i <= n; ++i)
      for (int j = 0; j <= n; ++j)
        if (i == 0 || j == 0 || i == n || j == n) REQUIRE(m.vertices[size_t(i * (n + 1) + j)] == before.vertices[size_t(i * (n + 1) + j)]);
    TriMesh same = before;
    smooth_mesh(same, 0, method);
    REQUIRE(same.vertices == before.vertices);
    REQUIRE_THROWS(smooth_mesh(same, -1, method));
  }
}

TEST_CASE("mesh processing: quadric decimation keeps a plane and hits the face target", "[udc][openmesh]") {
  const int n = 16;
  TriMesh m = patch(n, 0.0, 1);
  const MeshProcessStats s = decimate_mesh(m, 0.25);
  REQUIRE(s.faces_before == 2 * n * n);
  REQUIRE(s.faces_after == int64_t(m.faces.size()));
  REQUIRE(m.faces.size() <= size_t(2 * n * n / 4 + 8));
  REQUIRE(m.faces.size() >= 2);
  for (const Vec3d& p : m.vertices) REQUIRE(std::abs(p[2]) < 1e-9);  // collapses stay in the plane
  const MeshQuality q = mesh_quality(m);
  REQUIRE(q.manifold());
  REQUIRE(q.consistently_oriented());
  REQUIRE(q.components == 1);
  TriMesh all = patch(4, 0.0, 1);
  REQUIRE(decimate_mesh(all, 1.0).faces_after == 32);
  REQUIRE_THROWS(decimate_mesh(all, 0.0));
  REQUIRE_THROWS(decimate_mesh(all, 1.5));
}

TEST_CASE("mesh processing: non-manifold edges split off, reversed faces flipped, both survive", "[udc][openmesh]") {
  // Three triangles on the edge (0, 1): a non-manifold edge. Triangle 3 reuses edge (1, 2) of the
  // first in the same direction: it must be attached reversed.
  TriMesh m;
  m.vertices = {{0, 0, 0}, {1, 0, 0}, {0.5, 1, 0}, {0.5, -1, 0.2}, {0.5, 0, 1}, {1.5, 1, 0}};
  m.faces = {{0, 1, 2}, {1, 0, 3}, {0, 1, 4}, {1, 2, 5}};
  const MeshProcessStats v = halfedge_view(m);
  REQUIRE(v.faces_before == 4);
  REQUIRE(v.split_faces == 1);
  REQUIRE(v.flipped_faces == 1);
  // Decimation at ratio 1 is the round trip through OpenMesh: same vertices, the non-manifold edge
  // welded back, the reversed face now consistent.
  TriMesh back = m;
  decimate_mesh(back, 1.0);
  REQUIRE(back.vertices.size() == m.vertices.size());
  REQUIRE(back.faces.size() == 4);
  const MeshQuality q = mesh_quality(back);
  REQUIRE(q.non_manifold_edges == 1);
  // Smoothing moves no vertex of the split-off face (locked), whatever it does elsewhere.
  for (const Smoothing method : {Smoothing::laplace, Smoothing::taubin}) {
    TriMesh smooth = m;
    smooth_mesh(smooth, 5, method);
    for (int k : {0, 1, 4}) REQUIRE(smooth.vertices[size_t(k)] == m.vertices[size_t(k)]);
  }
}
