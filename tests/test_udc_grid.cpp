// The F/V layout of udc/udc_grid.h: which cubes carry a vertex, thresholding decoder outputs, V from
// refiner outputs; and the refiner's loss mask built from it (train/dataset.h vertex_mask).
#include <catch2/catch.hpp>
#include <cmath>

#include "tensor/rng.h"
#include "train/dataset.h"
#include "udc/extract.h"
#include "udc/udc_grid.h"

using namespace genudc;

TEST_CASE("udc grid: vertex mask marks the 4 cubes around a flagged edge", "[udc]") {
  Tensor f = Tensor::full({1, 3, 4, 4, 4}, -1.0f);
  f.data()[((0 * 4 + 1) * 4 + 2) * 4 + 3] = 1.0f;  // x edge leaving node (1, 2, 3)
  const Tensor m = vertex_mask(f);
  REQUIRE(m.shape() == Shape{1, 1, 4, 4, 4});
  int count = 0;
  for (int i = 0; i < 4; ++i)
    for (int j = 0; j < 4; ++j)
      for (int k = 0; k < 4; ++k) {
        const bool want = i == 1 && (j == 1 || j == 2) && (k == 2 || k == 3);
        REQUIRE((m.at({0, 0, i, j, k}) == 1.0f) == want);
        count += want;
      }
  REQUIRE(count == 4);
  // A z edge at the grid's last node plane only touches the cubes inside the array.
  Tensor g = Tensor::full({1, 3, 4, 4, 4}, -1.0f);
  g.data()[((2 * 4 + 0) * 4 + 0) * 4 + 0] = 1.0f;  // z edge leaving node (0, 0, 0)
  double s = 0;
  for (float v : vertex_mask(g).to_vector()) s += v;
  REQUIRE(s == 1.0);
  REQUIRE(vertex_mask(g).at({0, 0, 0, 0, 0}) == 1.0f);
}

TEST_CASE("udc grid: vertex mask = the cubes whose vertices udc extraction emits", "[udc]") {
  // Random inner flags on a UdcGrid; extraction in grid units with V = 0.5 puts each vertex at its
  // cube's centre, so floor(position) names the cube.
  const int X = 6;
  UdcGrid grid = make_empty_grid(X);
  Rng rng(21);
  Tensor f = Tensor::full({1, 3, X, X, X}, -1.0f);
  for (int c = 0; c < 3; ++c)
    for (int i = 0; i < X; ++i)
      for (int j = 0; j < X; ++j)
        for (int k = 0; k < X; ++k)
          if (grid.inner_edge(c, i, j, k) && rng.uniform() < 0.06f) {
            grid.F[grid.at(c, i, j, k)] = 1;
            f.data()[grid.at(c, i, j, k)] = 1.0f;
          }
  REQUIRE(grid.flagged_edges() > 10);
  ExtractOptions eo;
  eo.grid_units = true;
  const TriMesh mesh = extract_mesh(grid, eo);
  std::vector<float> want(size_t(X * X * X), 0.0f);
  for (const Vec3d& p : mesh.vertices)
    want[size_t((int(std::floor(p[0])) * X + int(std::floor(p[1]))) * X + int(std::floor(p[2])))] = 1.0f;
  REQUIRE(vertex_mask(f).to_vector() == want);
}

TEST_CASE("udc grid: threshold_faces keeps inner edges above the threshold only", "[udc]") {
  const int X = 4;
  UdcGrid g = make_empty_grid(X);
  std::vector<float> f_hat(3 * g.cells(), 1.0f);  // every entry "on", padding included
  f_hat[g.at(1, 2, 1, 3)] = -0.5f;
  f_hat[g.at(2, 1, 1, 0)] = 0.25f;
  const std::vector<uint8_t> F = threshold_faces(f_hat.data(), X, 0.5f);
  for (int c = 0; c < 3; ++c)
    for (int i = 0; i < X; ++i)
      for (int j = 0; j < X; ++j)
        for (int k = 0; k < X; ++k) {
          const size_t idx = g.at(c, i, j, k);
          REQUIRE(F[idx] == uint8_t(g.inner_edge(c, i, j, k) && f_hat[idx] > 0.5f));
        }
  REQUIRE(F[g.at(0, 0, 1, 1)] == 1);  // x edges may start at i = 0
  REQUIRE(F[g.at(0, 1, 0, 1)] == 0);  // but not at j = 0 (padding)
}

TEST_CASE("udc grid: vertices_from_output maps -1..1 to 0..1 on vertex cubes, 0.5 elsewhere", "[udc]") {
  const int X = 3;
  UdcGrid g = make_empty_grid(X);
  g.F[g.at(0, 1, 1, 1)] = 1;  // x edge from node (1, 1, 1): cubes (1, 0..1, 0..1)
  std::vector<float> v(3 * g.cells(), -3.0f);
  v[g.at(0, 1, 0, 0)] = 0.5f;
  v[g.at(2, 1, 1, 1)] = 2.0f;
  const std::vector<float> V = vertices_from_output(v.data(), g.F, X);
  REQUIRE(V[g.at(0, 1, 0, 0)] == 0.75f);
  REQUIRE(V[g.at(2, 1, 1, 1)] == 1.0f);   // clamped
  REQUIRE(V[g.at(1, 1, 1, 0)] == 0.0f);   // clamped
  REQUIRE(V[g.at(0, 0, 0, 0)] == 0.5f);   // no vertex
  REQUIRE(V[g.at(1, 2, 1, 1)] == 0.5f);
  int with_vertex = 0;
  for (int i = 0; i < X; ++i)
    for (int j = 0; j < X; ++j)
      for (int k = 0; k < X; ++k) with_vertex += cube_has_vertex(g.F.data(), X, i, j, k);
  REQUIRE(with_vertex == 4);
}
