// Fitting (udc/fit.h) and extraction (udc/extract.h): tie cases built on purpose, the QEF, the
// one-to-one property on every bundled mesh and resolution, and round-trip fidelity bounds.
#include <catch2/catch.hpp>
#include <algorithm>
#include <cmath>
#include <map>

#include "tensor/fileio.h"
#include "udc/extract.h"
#include "udc/fit.h"
#include "udc/mesh_io.h"
#include "udc/render.h"
#include "udc/roundtrip.h"
#include "udc/surface_distance.h"
#include "udc_test_util.h"

using namespace genudc;

namespace {

const UdcTransform kGridUnits;  // scale 1, offset 0: the mesh is given in grid units

TriMesh make_mesh(std::vector<Vec3d> v, std::vector<Tri> f) {
  TriMesh m;
  m.vertices = std::move(v);
  m.faces = std::move(f);
  m.source = "<test mesh>";
  return m;
}

// Flagged edges as (c, i, j, k) tuples.
std::vector<std::array<int, 4>> flagged(const UdcGrid& g) {
  std::vector<std::array<int, 4>> out;
  for (int c = 0; c < 3; ++c)
    for (int i = 0; i < g.X; ++i)
      for (int j = 0; j < g.X; ++j)
        for (int k = 0; k < g.X; ++k)
          if (g.F[g.at(c, i, j, k)]) out.push_back({c, i, j, k});
  return out;
}

int64_t count_axis(const UdcGrid& g, int c) {
  int64_t n = 0;
  for (const auto& e : flagged(g)) n += e[0] == c;
  return n;
}

}  // namespace

TEST_CASE("fit: a face lying exactly in a grid plane gives one sheet of edges, no boxes", "[udc][fit]") {
  // Square in the plane z = 4 (grid units), split along its diagonal, which runs through the lattice
  // points (2,2) .. (6,6): each must be counted once.
  const TriMesh m = make_mesh({{1.5, 1.5, 4}, {6.5, 1.5, 4}, {6.5, 6.5, 4}, {1.5, 6.5, 4}}, {{0, 1, 2}, {0, 2, 3}});
  FitStats st;
  const UdcGrid g = fit_udc_with(m, 8, kGridUnits, &st);
  REQUIRE(count_axis(g, 0) == 0);  // lines in the plane never hit it
  REQUIRE(count_axis(g, 1) == 0);
  REQUIRE(st.crossings_axis[2] == 25);  // 5 x 5 lattice lines, once each
  REQUIRE(count_axis(g, 2) == 25);
  for (const auto& e : flagged(g)) {
    REQUIRE(e[3] == 4);  // the hit on node k = 4 belongs to edge [4, 5): the plane moved by +e_z
    REQUIRE(e[1] >= 2);
    REQUIRE(e[1] <= 6);
    REQUIRE(e[2] >= 2);
    REQUIRE(e[2] <= 6);
  }
  // The vertices sit on the plane (QEF), strictly inside their cubes.
  const TriMesh out = extract_mesh(g, {});
  REQUIRE(out.faces.size() == 2 * 25);
  for (const Vec3d& p : out.vertices) REQUIRE(p[2] == Approx(4.0 + kFitInset).margin(1e-6));
}

TEST_CASE("fit: a vertex exactly on a grid node is counted once", "[udc][fit]") {
  // Pyramid z = f(x, y), apex on node (4, 4, 4): the z-line through the apex touches 4 triangles.
  const TriMesh m = make_mesh({{4, 4, 4}, {1.5, 1.5, 2.5}, {6.5, 1.5, 2.5}, {6.5, 6.5, 2.5}, {1.5, 6.5, 2.5}},
                              {{0, 1, 2}, {0, 2, 3}, {0, 3, 4}, {0, 4, 1}});
  FitStats st;
  const UdcGrid g = fit_udc_with(m, 8, kGridUnits, &st);
  // Moved by (e_x, e_y, e_z), the apex line meets a slope just below the apex: edge [3, 4).
  REQUIRE(g.F[g.at(2, 4, 4, 3)] == 1);
  REQUIRE(g.F[g.at(2, 4, 4, 4)] == 0);
  // A graph over (x, y): every z-line crosses at most once, so crossings == distinct flagged z-edges,
  // and every lattice line (2..6)^2 inside the base crosses.
  REQUIRE(st.crossings_axis[2] == count_axis(g, 2));
  REQUIRE(st.crossings_axis[2] == 25);
}

TEST_CASE("fit: an edge along a grid line, shared by two triangles, is crossed once per line", "[udc][fit]") {
  // Tilted strip whose shared edge lies on the x-line (y, z) = (4, 4).
  const TriMesh m = make_mesh({{1, 4, 4}, {7, 4, 4}, {4, 7, 5.5}, {4, 1, 2.5}}, {{0, 1, 2}, {1, 0, 3}});
  FitStats st;
  const UdcGrid g = fit_udc_with(m, 8, kGridUnits, &st);
  REQUIRE(count_axis(g, 0) == 0);  // both triangles contain the x direction
  for (int i = 2; i <= 6; ++i) {
    INFO("i = " << i);
    // y-line (x, z) = (i, 4) and z-line (x, y) = (i, 4) through the shared edge, crossed exactly at
    // node (i, 4, 4): one edge on either side of it.
    REQUIRE(g.F[g.at(1, i, 3, 4)] + g.F[g.at(1, i, 4, 4)] == 1);
    REQUIRE(g.F[g.at(2, i, 4, 3)] + g.F[g.at(2, i, 4, 4)] == 1);
  }
  // The strip is a graph over (x, y) and over (x, z): one crossing per line, none counted twice.
  REQUIRE(st.crossings_axis[1] == count_axis(g, 1));
  REQUIRE(st.crossings_axis[2] == count_axis(g, 2));
}

TEST_CASE("fit: a closed surface with all vertices on grid nodes is crossed evenly by every line", "[udc][fit]") {
  // Octahedron |x-8| + |y-8| + |z-8| <= 6: lines through its vertices, along its edges, tangent to it.
  const TriMesh m = make_mesh({{14, 8, 8}, {2, 8, 8}, {8, 14, 8}, {8, 2, 8}, {8, 8, 14}, {8, 8, 2}},
                              {{0, 2, 4}, {2, 1, 4}, {1, 3, 4}, {3, 0, 4}, {2, 0, 5}, {1, 2, 5}, {3, 1, 5}, {0, 3, 5}});
  FitStats st;
  fit_udc_with(m, 16, kGridUnits, &st);
  for (int a = 0; a < 3; ++a) {
    // 61 lattice lines pass through the interior (2 crossings each); the 24 lines touching the
    // boundary cross 0 or 2 times, never once.
    REQUIRE(st.crossings_axis[a] % 2 == 0);
    REQUIRE(st.crossings_axis[a] >= 2 * 61);
    REQUIRE(st.crossings_axis[a] <= 2 * (61 + 24));
  }
}

TEST_CASE("extract: --orient winds every component consistently, closed ones outwards", "[udc][extract]") {
  const TriMesh m = read_mesh(udc_test::mesh_dir() + "/npm_bunny.obj");
  ExtractOptions eo;
  eo.orient = true;
  eo.grid_units = true;
  const TriMesh out = extract_mesh(fit_udc(m, 32), eo);
  std::map<std::pair<int, int>, int> dir;
  for (const Tri& t : out.faces)
    for (int e = 0; e < 3; ++e) dir[{t[e], t[(e + 1) % 3]}]++;
  int64_t manifold = 0, consistent = 0;
  std::map<std::pair<int, int>, int> undirected;
  for (const auto& d : dir) undirected[{std::min(d.first.first, d.first.second), std::max(d.first.first, d.first.second)}] += d.second;
  for (const auto& u : undirected) {
    if (u.second != 2) continue;
    ++manifold;
    consistent += dir.count(u.first) && dir.count({u.first.second, u.first.first});
  }
  REQUIRE(manifold > 1000);
  REQUIRE(consistent == manifold);
  double vol = 0;
  for (const Tri& t : out.faces) {
    const Vec3d &a = out.vertices[size_t(t[0])], &b = out.vertices[size_t(t[1])], &c = out.vertices[size_t(t[2])];
    vol += a[0] * (b[1] * c[2] - b[2] * c[1]) - a[1] * (b[0] * c[2] - b[2] * c[0]) + a[2] * (b[0] * c[1] - b[1] * c[0]);
  }
  REQUIRE(vol > 0);
}

TEST_CASE("fit: the QEF puts sharp corners on the corner; plain cubes get 0.5", "[udc][fit]") {
  // Axis-aligned box (2.3 .. 5.7)^3 in grid units, 12 triangles.
  const double lo = 2.3, hi = 5.7;
  std::vector<Vec3d> v;
  for (int c = 0; c < 8; ++c) v.push_back({c & 1 ? hi : lo, c & 2 ? hi : lo, c & 4 ? hi : lo});
  const TriMesh m = make_mesh(v, {{0, 2, 1}, {1, 2, 3}, {4, 5, 6}, {5, 7, 6}, {0, 1, 4}, {1, 5, 4},
                                  {2, 6, 3}, {3, 6, 7}, {0, 4, 2}, {2, 4, 6}, {1, 3, 5}, {3, 7, 5}});
  const UdcGrid g = fit_udc_with(m, 8, kGridUnits);
  const size_t nc = g.cells();
  for (int a = 0; a < 3; ++a) {
    REQUIRE(g.V[a * nc + g.at(0, 2, 2, 2)] == Approx(0.3).margin(1e-5));  // corner (2.3, 2.3, 2.3)
    REQUIRE(g.V[a * nc + g.at(0, 5, 5, 5)] == Approx(0.7).margin(1e-5));  // corner (5.7, 5.7, 5.7)
  }
  REQUIRE(g.V[g.at(0, 2, 3, 3)] == Approx(0.3).margin(1e-5));  // on the face x = 2.3
  REQUIRE(g.V[g.at(0, 0, 0, 0)] == 0.5f);                      // no crossing
  REQUIRE(g.V[g.at(0, 4, 4, 4)] == 0.5f);                      // inside, no crossing
}

TEST_CASE("fit: a lower QEF cut-off keeps a shallow ridge the default smooths, and changes V only", "[udc][fit]") {
  // A roof in grid units: two slopes of 8 degrees meeting at the ridge y = 4.37, z = 4.4 (normals 16
  // degrees apart: small/large eigenvalue tan^2(8 deg) = 0.0198, dropped at 0.05, kept at 0.01).
  const double t = std::tan(8.0 * M_PI / 180), yr = 4.37, zr = 4.4, y0 = 1.3, y1 = 7.4;
  const TriMesh m = make_mesh({{1.2, y0, zr - t * (yr - y0)}, {6.8, y0, zr - t * (yr - y0)}, {1.2, yr, zr},
                               {6.8, yr, zr}, {1.2, y1, zr - t * (y1 - yr)}, {6.8, y1, zr - t * (y1 - yr)}},
                              {{0, 1, 3}, {0, 3, 2}, {2, 3, 5}, {2, 5, 4}});
  const SurfaceDistance sd(m);
  // Largest distance from the roof of the vertices of the cubes the ridge runs through (j = 4).
  auto ridge_error = [&](const UdcGrid& g) {
    const size_t nc = g.cells();
    double worst = 0;
    int cubes = 0;
    for (int i = 0; i < g.X; ++i)
      for (int k = 0; k < g.X; ++k) {
        const size_t id = g.at(0, i, 4, k);
        const Vec3d p{i + g.V[id], 4 + g.V[nc + id], k + g.V[2 * nc + id]};
        if (g.V[id] == 0.5f && g.V[nc + id] == 0.5f && g.V[2 * nc + id] == 0.5f) continue;  // no crossing
        ++cubes;
        worst = std::max(worst, std::sqrt(sd.distance_squared(p)));
      }
    REQUIRE(cubes >= 6);
    return worst;
  };
  FitOptions low;
  low.qef_cutoff = 0.01;
  const UdcGrid a = fit_udc_with(m, 8, kGridUnits), b = fit_udc_with(m, 8, kGridUnits, nullptr, low);
  REQUIRE(a.F == b.F);
  REQUIRE(ridge_error(a) > 0.01);   // the ridge direction is dropped: vertices at the mass point, below it
  REQUIRE(ridge_error(b) < 1e-4);   // kept: on the ridge
  for (double bad : {0.0, 1.0, -0.1}) {
    FitOptions o;
    o.qef_cutoff = bad;
    REQUIRE_THROWS_AS(fit_udc_with(m, 8, kGridUnits, nullptr, o), std::invalid_argument);
  }
}

TEST_CASE("fit: normalisation centres the bounding box with the margin; bad meshes are rejected", "[udc][fit]") {
  const TriMesh m = read_mesh(udc_test::mesh_dir() + "/npm_bunny.obj");
  for (int X : {17, 64}) {
    const UdcTransform t = normalization_for(m, X);
    Vec3d lo{1e30, 1e30, 1e30}, hi{-1e30, -1e30, -1e30};
    double worst_back = 0;
    for (const Vec3d& p : m.vertices) {
      const Vec3d g = t.to_grid(p);
      for (int a = 0; a < 3; ++a) {
        lo[a] = std::min(lo[a], g[a]);
        hi[a] = std::max(hi[a], g[a]);
      }
      const Vec3d back = t.to_input(g);
      for (int a = 0; a < 3; ++a) worst_back = std::max(worst_back, std::fabs(back[a] - p[a]));
    }
    REQUIRE(worst_back < 1e-12);
    double longest = 0;
    for (int a = 0; a < 3; ++a) {
      REQUIRE(lo[a] >= kFitMarginCells - 1e-9);
      REQUIRE(hi[a] <= X - kFitMarginCells + 1e-9);
      REQUIRE(0.5 * (lo[a] + hi[a]) == Approx(0.5 * X));
      longest = std::max(longest, hi[a] - lo[a]);
    }
    REQUIRE(longest == Approx(X - 2 * kFitMarginCells));
    const UdcGrid g = fit_udc(m, X);  // an odd resolution works too: padding stays zero, V in range
    int64_t padding = 0, out_of_range = 0;
    for (const auto& e : flagged(g)) padding += !g.inner_edge(e[0], e[1], e[2], e[3]);
    for (float v : g.V) out_of_range += !(v >= float(kFitInset) && v <= float(1 - kFitInset));
    REQUIRE(padding == 0);
    REQUIRE(out_of_range == 0);
  }
  const TriMesh point = make_mesh({{1, 1, 1}, {1, 1, 1}, {1, 1, 1}}, {{0, 1, 2}});
  REQUIRE_THROWS_WITH(fit_udc(point, 32), Catch::Contains("zero extent"));
  REQUIRE_THROWS_AS(fit_udc(m, 1), std::invalid_argument);
  REQUIRE_THROWS_AS(fit_udc(m, 1024), std::invalid_argument);
}

TEST_CASE("fit, round trip, render: vertices no face uses do not count, however far away", "[udc][fit]") {
  // Real files carry stray vertices; one far away once made `genudc fit` refuse the mesh.
  const TriMesh plain = read_mesh(udc_test::mesh_dir() + "/npm_bunny.obj");
  udc_test::TempDir dir;
  TriMesh with_stray = plain;
  with_stray.vertices.push_back({1e9, -3e8, 7e8});
  with_stray.vertices.insert(with_stray.vertices.begin(), {-1e12, 0, 5});  // index 0: shift the faces
  for (Tri& t : with_stray.faces)
    for (int32_t& v : t) ++v;
  write_mesh(dir.file("stray.obj"), with_stray);
  const TriMesh m = read_mesh(dir.file("stray.obj"));  // as `genudc fit` reads it
  REQUIRE(m.vertices.size() == plain.vertices.size() + 2);

  const UdcGrid a = fit_udc(plain, 32), b = fit_udc(m, 32);
  REQUIRE(b.transform.scale == a.transform.scale);
  for (int k = 0; k < 3; ++k) REQUIRE(b.transform.offset[k] == a.transform.offset[k]);
  REQUIRE(b.F == a.F);
  REQUIRE(b.V == a.V);
  const RoundTripResult ra = roundtrip(plain, 32, 2000, 1), rb = roundtrip(m, 32, 2000, 1);
  REQUIRE(rb.longest_side == ra.longest_side);
  REQUIRE(rb.chamfer.l1() == ra.chamfer.l1());
  REQUIRE(rb.nc() == ra.nc());
  REQUIRE(rb.f_half_cell() == ra.f_half_cell());
  REQUIRE(rb.edge_chamfer() == ra.edge_chamfer());
  REQUIRE(render_mesh(m, 64).rgb == render_mesh(plain, 64).rgb);  // not shrunk to a dot
  // With a given transform, only a used vertex far outside the grid is refused.
  const TriMesh grid_units = make_mesh({{2, 2, 2}, {9, 2, 2}, {2, 9, 5}, {1e7, 1e7, 1e7}}, {{0, 1, 2}});
  REQUIRE(fit_udc_with(grid_units, 16, kGridUnits).flagged_edges() > 0);
  const TriMesh far_used = make_mesh(grid_units.vertices, {{0, 1, 3}});
  REQUIRE_THROWS_WITH(fit_udc_with(far_used, 16, kGridUnits), Catch::Contains("vertex 3 lies far outside"));
}

TEST_CASE("fit: duplicate and degenerate triangles do not change the flags", "[udc][fit]") {
  TriMesh m = read_mesh(udc_test::mesh_dir() + "/cgal_pig.off");
  const UdcTransform t = normalization_for(m, 32);
  const UdcGrid a = fit_udc_with(m, 32, t);
  const size_t nf = m.faces.size();
  for (size_t f = 0; f < nf; f += 3) m.faces.push_back(m.faces[f]);                          // duplicates
  for (size_t f = 0; f < nf; f += 5) m.faces.push_back({m.faces[f][0], m.faces[f][0], m.faces[f][1]});  // degenerate
  const UdcGrid b = fit_udc_with(m, 32, t);
  REQUIRE(a.F == b.F);
  REQUIRE(std::all_of(b.V.begin(), b.V.end(), [](float v) { return std::isfinite(v); }));
}

TEST_CASE("extract: one flagged edge gives one quad of the 4 cubes around it, padding is ignored", "[udc][extract]") {
  UdcGrid g = make_empty_grid(4);
  g.F[g.at(0, 1, 2, 2)] = 1;  // x-edge from node (1,2,2): cubes (1,1,1), (1,2,1), (1,2,2), (1,1,2)
  g.F[g.at(0, 1, 0, 2)] = 1;  // padding (j = 0): ignored
  const TriMesh m = extract_mesh(g, ExtractOptions{});
  REQUIRE(m.vertices.size() == 4);
  REQUIRE(m.faces.size() == 2);
  // Vertices numbered in (i, j, k) order: (1,1,1), (1,1,2), (1,2,1), (1,2,2), each at cube + 0.5.
  REQUIRE(m.vertices[0] == Vec3d{1.5, 1.5, 1.5});
  REQUIRE(m.vertices[3] == Vec3d{1.5, 2.5, 2.5});
  // Reference winding: [v(i,j-1,k-1), v(i,j,k-1), v(i,j,k)], [v(i,j-1,k-1), v(i,j,k), v(i,j-1,k)].
  REQUIRE(m.faces[0] == Tri{0, 2, 3});
  REQUIRE(m.faces[1] == Tri{0, 3, 1});
  // Normal along +x.
  const Vec3d &a = m.vertices[0], &b = m.vertices[2], &c = m.vertices[3];
  const double nx = (b[1] - a[1]) * (c[2] - a[2]) - (b[2] - a[2]) * (c[1] - a[1]);
  REQUIRE(nx > 0);
  // Input units: the inverse transform.
  g.transform.scale = 2;
  g.transform.offset = {1, 0, 0};
  const TriMesh mi = extract_mesh(g, {});
  REQUIRE(mi.vertices[0] == Vec3d{0.25, 0.75, 0.75});
  // Shape-chosen diagonal: moving one vertex makes the other diagonal shorter.
  g.V[g.at(0, 1, 2, 1) + g.cells()] = 0.05f;  // cube (1,2,1): y -> 2.05
  g.V[g.at(0, 1, 1, 2) + g.cells()] = 0.95f;  // cube (1,1,2): y -> 1.95
  ExtractOptions sd;
  sd.shape_diagonal = true;
  sd.grid_units = true;
  const TriMesh ms = extract_mesh(g, sd);
  REQUIRE(ms.faces[0] == Tri{0, 2, 1});  // diagonal (1,2,1)-(1,1,2)
  REQUIRE(ms.faces[1] == Tri{2, 3, 1});
}

TEST_CASE("fit/extract: one-to-one on every bundled mesh and resolution", "[udc][fit][extract]") {
  // 256^3 (250 MB per grid) on every 4th mesh: enough to exercise it, and the suite stays fast.
  std::vector<int> resolutions = {32, 64, 128};
  if (!udc_test::quick()) resolutions.push_back(256);
  const std::vector<std::string> meshes = udc_test::bundled_meshes();
  UdcGrid g, refit;  // reused buffers: fresh 256^3 grids cost more in page faults than the fits
  for (int X : resolutions) {
    for (size_t n = 0; n < meshes.size(); n += (X == 256 ? 4 : 1)) {
      const std::string& f = meshes[n];
      INFO(f << " at " << X);
      const TriMesh m = read_mesh(f);
      fit_udc_into(m, X, normalization_for(m, X), g);
      REQUIRE(g.flagged_edges() > 0);
      ExtractOptions grid_units;
      grid_units.grid_units = true;
      grid_units.shape_diagonal = (X == 64);  // the diagonal choice must not matter
      fit_udc_into(extract_mesh(g, grid_units), X, kGridUnits, refit);
      REQUIRE(refit.F == g.F);
      if (X == 64) {  // in input units with the stored transform too
        fit_udc_into(extract_mesh(g, {}), X, g.transform, refit);
        REQUIRE(refit.F == g.F);
      }
    }
  }
}

TEST_CASE("fit/extract: round-trip Chamfer-L1 bounds on the bundled meshes at 32^3 and 64^3", "[udc][fit][extract]") {
  const int points = udc_test::quick() ? 3000 : 10000;
  for (int X : {32, 64}) {
    std::vector<double> l1;
    for (const std::string& f : udc_test::bundled_meshes()) {
      const RoundTripResult r = roundtrip(read_mesh(f), X, points, 7);
      INFO(f << " at " << X << ": " << r.l1_cells() << " cells");
      REQUIRE(r.l1_cells() < 0.25);  // every mesh within a quarter cell of its resolution
      l1.push_back(r.l1_cells());
    }
    std::sort(l1.begin(), l1.end());
    const double median = l1[l1.size() / 2], p90 = l1[size_t(0.9 * double(l1.size() - 1))];
    INFO("X = " << X << " median " << median << " p90 " << p90);
    REQUIRE(median <= 0.05);
    REQUIRE(p90 <= 0.15);
  }
}
