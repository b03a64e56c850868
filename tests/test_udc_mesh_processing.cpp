// OpenMesh post-processing (udc/mesh_processing.h): smoothing, decimation, and the half-edge
// conversion of non-manifold and inconsistently oriented meshes.
#include <catch2/catch.hpp>
#include <cmath>

#include "tensor/rng.h"
#include "udc/mesh_processing.h"
#include "udc/surface_metrics.h"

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

}  // namespace

TEST_CASE("mesh processing: Laplacian smoothing flattens noise and keeps the boundary", "[udc][openmesh]") {
  const int n = 12;
  TriMesh m = patch(n, 0.4, 3);
  const TriMesh before = m;
  const MeshProcessStats s = smooth_mesh(m, 10);
  REQUIRE(s.split_faces == 0);
  REQUIRE(s.flipped_faces == 0);
  REQUIRE(m.faces == before.faces);
  REQUIRE(m.vertices.size() == before.vertices.size());
  REQUIRE(inner_z_energy(m, n) < 0.1 * inner_z_energy(before, n));
  for (int i = 0; i <= n; ++i)
    for (int j = 0; j <= n; ++j)
      if (i == 0 || j == 0 || i == n || j == n) REQUIRE(m.vertices[size_t(i * (n + 1) + j)] == before.vertices[size_t(i * (n + 1) + j)]);
  TriMesh same = before;
  smooth_mesh(same, 0);
  REQUIRE(same.vertices == before.vertices);
  REQUIRE_THROWS(smooth_mesh(same, -1));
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
  TriMesh smooth = m;
  smooth_mesh(smooth, 5);
  for (int k : {0, 1, 4}) REQUIRE(smooth.vertices[size_t(k)] == m.vertices[size_t(k)]);
}
