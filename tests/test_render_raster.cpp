// z-buffer rasteriser and shaded previews (the PNG writer: test_png.cpp).
#include <catch2/catch.hpp>
#include <cmath>
#include <cstring>
#include <string>

#include "udc/raster.h"
#include "udc/render.h"

using namespace genudc;

namespace {

TriMesh square(double x0, double y0, double x1, double y1, double z) {
  TriMesh m;
  m.vertices = {{x0, y0, z}, {x1, y0, z}, {x1, y1, z}, {x0, y1, z}};
  m.faces = {{0, 1, 2}, {0, 2, 3}};
  return m;
}

// Orthographic camera looking down -z at the square [-1, 1]^2 mapped onto the whole image.
Camera ortho_camera() {
  Camera cam;
  cam.eye = {0, 0, 5};
  cam.half_height = 1;
  return cam;
}

}  // namespace

TEST_CASE("raster: pixel-aligned square covers exactly its pixels, once", "[render]") {
  // 16x16 image over [-1,1]^2: pixel size 1/8. Square [-0.5, 0.75] x [-0.25, 0.5] covers 10 x 6 pixels.
  const TriMesh m = square(-0.5, -0.25, 0.75, 0.5, 0);
  const RasterImage img = rasterize(m, ortho_camera(), 16, 16);
  int covered = 0;
  for (int y = 0; y < 16; ++y)
    for (int x = 0; x < 16; ++x) {
      const bool in = x >= 4 && x < 14 && y >= 4 && y < 10;  // y = 0 is the top (world y = 1)
      REQUIRE((img.face[y * 16 + x] >= 0) == in);
      covered += in;
    }
  REQUIRE(covered == 60);
  // Each triangle alone: the union is the square and no pixel is counted twice (top-left rule).
  std::vector<uint8_t> m0, m1;
  TriMesh t0 = m, t1 = m;
  t0.faces = {m.faces[0]};
  t1.faces = {m.faces[1]};
  rasterize_silhouette(t0, ortho_camera(), 16, 16, m0);
  rasterize_silhouette(t1, ortho_camera(), 16, 16, m1);
  int sum = 0;
  for (int i = 0; i < 256; ++i) {
    REQUIRE(m0[i] + m1[i] <= 1);
    sum += m0[i] + m1[i];
  }
  REQUIRE(sum == 60);
}

TEST_CASE("raster: fan of triangles through pixel centres has no gaps or overlaps", "[render]") {
  // 12 triangles around the centre of a 9x9 image whose vertices sit exactly on pixel centres.
  TriMesh fan;
  fan.vertices.push_back({1.0 / 9, -1.0 / 9, 0});  // pixel (5, 5) centre in NDC
  const int k = 12;
  for (int i = 0; i < k; ++i) {
    const double a = 2 * M_PI * i / k;
    fan.vertices.push_back({0.8 * std::cos(a), 0.8 * std::sin(a), 0});
  }
  for (int i = 0; i < k; ++i) fan.faces.push_back({0, 1 + i, 1 + (i + 1) % k});
  std::vector<int> count(81, 0);
  for (int i = 0; i < k; ++i) {
    TriMesh one = fan;
    one.faces = {fan.faces[i]};
    std::vector<uint8_t> mask;
    rasterize_silhouette(one, ortho_camera(), 9, 9, mask);
    for (int p = 0; p < 81; ++p) count[p] += mask[p];
  }
  std::vector<uint8_t> all;
  rasterize_silhouette(fan, ortho_camera(), 9, 9, all);
  for (int p = 0; p < 81; ++p) {
    REQUIRE(count[p] <= 1);
    REQUIRE(count[p] == all[p]);
  }
  REQUIRE(all[5 * 9 + 5] == 1);
}

TEST_CASE("raster: depth test keeps the nearest surface, both cameras", "[render]") {
  TriMesh m = square(-0.9, -0.9, 0.9, 0.9, -1.0);  // far (z = -1: depth 6 from eye z = 5)
  const TriMesh near = square(-0.3, -0.3, 0.3, 0.3, 1.0);  // near (depth 4), drawn second
  for (const Vec3d& v : near.vertices) m.vertices.push_back(v);
  m.faces.push_back({4, 5, 6});
  m.faces.push_back({4, 6, 7});
  for (bool persp : {false, true}) {
    Camera cam = ortho_camera();
    cam.perspective = persp;
    cam.fov_y_deg = 30;
    const RasterImage img = rasterize(m, cam, 32, 32);
    const int c = 16 * 32 + 16;
    REQUIRE(img.face[c] >= 2);
    REQUIRE(img.depth[c] == Approx(4.0).margin(1e-5));
    const int edge = 16 * 32 + 10;  // left of the near square, inside the far one (both cameras)
    REQUIRE(img.face[edge] < 2);
    REQUIRE(img.face[edge] >= 0);
    REQUIRE(img.depth[edge] == Approx(6.0).margin(1e-5));
    REQUIRE(std::isinf(img.depth[0]));
    REQUIRE(img.face[0] == -1);
  }
}

TEST_CASE("raster: perspective projects a point where the pinhole model puts it", "[render]") {
  // Camera at the origin looking down -z, fov 90: a point at (0.5, 0, -1) lands at x = 0.75 W.
  Camera cam;
  cam.eye = {0, 0, 0};
  cam.target = {0, 0, -1};
  cam.perspective = true;
  cam.fov_y_deg = 90;
  const double e = 0.01;
  TriMesh dot;
  dot.vertices = {{0.5 - e, -e, -1}, {0.5 + e, -e, -1}, {0.5, e, -1}};
  dot.faces = {{0, 1, 2}};
  const RasterImage img = rasterize(dot, cam, 100, 100);
  double sx = 0, n = 0;
  for (int y = 0; y < 100; ++y)
    for (int x = 0; x < 100; ++x)
      if (img.face[y * 100 + x] == 0) {
        sx += x + 0.5;
        n += 1;
        REQUIRE(std::abs(y + 0.5 - 50) <= 1.5);
      }
  REQUIRE(n > 0);
  REQUIRE(sx / n == Approx(75).margin(0.6));
}

TEST_CASE("render: preview is two-sided, grid lays out cells", "[render]") {
  TriMesh cube;
  for (int i = 0; i < 8; ++i) cube.vertices.push_back({double(i & 1), double((i >> 1) & 1), double((i >> 2) & 1)});
  const int q[6][4] = {{0, 1, 3, 2}, {4, 6, 7, 5}, {0, 4, 5, 1}, {2, 3, 7, 6}, {0, 2, 6, 4}, {1, 5, 7, 3}};
  for (const auto& f : q) {
    cube.faces.push_back({f[0], f[1], f[2]});
    cube.faces.push_back({f[0], f[2], f[3]});
  }
  TriMesh flipped = cube;
  for (Tri& t : flipped.faces) std::swap(t[1], t[2]);
  const RgbImage a = render_mesh(cube, 48), b = render_mesh(flipped, 48);
  REQUIRE(a.rgb == b.rgb);
  const uint8_t* centre = &a.rgb[(24 * 48 + 24) * 3];
  REQUIRE(int(centre[0]) + centre[1] + centre[2] < 3 * 250);  // the cube is drawn
  REQUIRE(a.rgb[0] == 255);                                    // corner is background
  const RgbImage g = render_grid_image({cube, TriMesh{}, cube}, 2, 2, 48);
  REQUIRE(g.width == 96);
  REQUIRE(g.height == 96);
  for (int y = 0; y < 48; ++y)
    REQUIRE(std::memcmp(&g.rgb[size_t(y) * 96 * 3], &a.rgb[size_t(y) * 48 * 3], 48 * 3) == 0);
  for (int y = 0; y < 48; ++y)  // the empty mesh's cell is blank
    for (int x = 48; x < 96; ++x) REQUIRE(g.rgb[(size_t(y) * 96 + x) * 3] == 255);
  REQUIRE_THROWS_AS(render_grid_image({cube, cube, cube}, 1, 2, 16), std::invalid_argument);
}
