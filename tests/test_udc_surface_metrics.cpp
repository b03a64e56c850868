// Surface metrics (udc/surface_metrics.h): normal consistency and F-score of a round trip, the
// closest-face query, and mesh-quality counts on small hand-made meshes.
#include <catch2/catch.hpp>
#include <cmath>
#include <nlohmann/json.hpp>

#include "udc/roundtrip.h"
#include "udc/surface_metrics.h"

using namespace genudc;

namespace {

TriMesh make_mesh(std::vector<Vec3d> v, std::vector<Tri> f) {
  TriMesh m;
  m.vertices = std::move(v);
  m.faces = std::move(f);
  m.source = "<test mesh>";
  return m;
}

// Closed axis-aligned box, outward winding, 12 triangles.
TriMesh box(const Vec3d& lo, const Vec3d& hi) {
  std::vector<Vec3d> v;
  for (int c = 0; c < 8; ++c) v.push_back({c & 1 ? hi[0] : lo[0], c & 2 ? hi[1] : lo[1], c & 4 ? hi[2] : lo[2]});
  return make_mesh(v, {{0, 2, 1}, {1, 2, 3}, {4, 5, 6}, {5, 7, 6}, {0, 1, 4}, {1, 5, 4},
                       {2, 6, 3}, {3, 6, 7}, {0, 4, 2}, {2, 4, 6}, {1, 3, 5}, {3, 7, 5}});
}

// The 4 faces of tetrahedron (a, b, c, d), consistently wound (every edge traversed both ways).
void add_tet(std::vector<Tri>& f, int32_t a, int32_t b, int32_t c, int32_t d) {
  f.push_back({a, c, b});
  f.push_back({a, b, d});
  f.push_back({a, d, c});
  f.push_back({b, c, d});
}

}  // namespace

TEST_CASE("surface metrics: a closed box round trip has NC above 0.99 and F at one cell of 1", "[udc][metrics]") {
  const TriMesh m = box({-0.3, 0.1, 0.2}, {0.7, 0.8, 0.7});
  for (bool orient : {false, true}) {
    ExtractOptions eo;
    eo.orient = orient;
    const RoundTripResult r = roundtrip(m, 32, 20000, 3, eo);
    INFO("orient " << orient << ": NC " << r.nc() << " oriented " << r.nc_oriented() << " F@0.5 "
                   << r.f_half_cell() << " F@1 " << r.f_one_cell());
    REQUIRE(r.cell == Approx(1.0 / 29.0));  // longest side 1 -> X - 3 cells
    REQUIRE(r.nc() > 0.99);
    REQUIRE(r.f_one_cell() == 1.0);
    REQUIRE(r.f_half_cell() > 0.99);
    REQUIRE(r.surface.skipped == 0);
    REQUIRE(r.quality.boundary_edges == 0);
    REQUIRE(r.quality.non_manifold_edges == 0);
    REQUIRE(r.quality.non_manifold_vertices == 0);
    REQUIRE(r.quality.components == 1);
    if (orient) {
      REQUIRE(r.quality.consistently_oriented());
      REQUIRE(r.nc_oriented() > 0.99);  // outward like the input
    }
  }
}

TEST_CASE("surface metrics: compare_surfaces keeps the Chamfer of chamfer_point_to_surface bit for bit", "[udc][metrics]") {
  const TriMesh a = box({0, 0, 0}, {1, 1, 1}), b = box({0.05, 0, 0}, {1, 1.1, 1});
  const ChamferResult c = chamfer_point_to_surface(a, b, 5000, 11);
  const SurfaceComparison s = compare_surfaces(a, b, 5000, 11, {0.01, 0.2});
  REQUIRE(s.chamfer.l1_ab == c.l1_ab);
  REQUIRE(s.chamfer.l1_ba == c.l1_ba);
  REQUIRE(s.chamfer.l2_ab == c.l2_ab);
  REQUIRE(s.chamfer.l2_ba == c.l2_ba);
  // Every point of b is within 0.2 of a and the other way round; at 0.01 the moved faces are out.
  REQUIRE(s.fscore[1].f() == 1.0);
  REQUIRE(s.fscore[0].precision < 0.9);
  REQUIRE(s.fscore[0].recall < 0.9);
  // A mesh against itself: NC 1 both ways, oriented too.
  const SurfaceComparison self = compare_surfaces(a, a, 3000, 5, {1e-9});
  REQUIRE(self.nc() == Approx(1.0).margin(1e-12));
  REQUIRE(self.nc_oriented() == Approx(1.0).margin(1e-12));
  REQUIRE(self.fscore[0].f() == 1.0);
  // Flipped winding: unoriented NC unchanged, oriented -1.
  TriMesh flipped = a;
  for (Tri& t : flipped.faces) std::swap(t[1], t[2]);
  const SurfaceComparison fl = compare_surfaces(a, flipped, 3000, 5, {1e-9});
  REQUIRE(fl.nc() == Approx(1.0).margin(1e-12));
  REQUIRE(fl.nc_oriented() == Approx(-1.0).margin(1e-12));
}

TEST_CASE("surface metrics: the NC breakdown puts a fin's loss in the far, perpendicular bin and adds up to 1 - NC",
          "[udc][metrics]") {
  // a: the unit square at z = 0; b: the same square and a vertical fin x = 0.5, z in [0.2, 1.2] (same area).
  const TriMesh a = make_mesh({{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0}}, {{0, 1, 2}, {0, 2, 3}});
  const TriMesh b = make_mesh({{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0}, {0.5, 0, 0.2}, {0.5, 1, 0.2}, {0.5, 1, 1.2},
                               {0.5, 0, 1.2}},
                              {{0, 1, 2}, {0, 2, 3}, {4, 5, 6}, {4, 6, 7}});
  const int n = 4000;
  const SurfaceComparison s = compare_surfaces(a, b, n, 7, {0.1, 0.5});
  const NcBreakdown &ab = s.nc_ab_bins, &ba = s.nc_ba_bins;
  REQUIRE(ab.distance_bins == 3);
  REQUIRE(ab.share.size() == size_t(3 * kNcCosBins));
  // Every sample of a lies on b's square: near, parallel, no loss.
  REQUIRE(ab.share_at(0, kNcCosBins - 1) == 1.0);
  REQUIRE(ab.loss_from(0) == 0.0);
  // b's fin: at 0.2 to 1.2 from a (bins 1 and 2), |cos| = 0 (bin 0), each sample losing 1 / (2 n).
  const double fin = ba.share_at(1, 0) + ba.share_at(2, 0);
  REQUIRE(fin == Approx(0.5).margin(0.03));
  REQUIRE(ba.share_at(1, 0) == Approx(0.3 * 0.5).margin(0.03));  // z in [0.2, 0.5)
  REQUIRE(ba.share_at(0, kNcCosBins - 1) == Approx(1 - fin).margin(1e-12));
  REQUIRE(ba.loss_from(1) == Approx(fin / 2).margin(1e-12));
  REQUIRE(ba.loss_from(0) == Approx(1 - s.nc()).margin(1e-12));
  for (const NcBreakdown* d : {&ab, &ba}) REQUIRE(d->share_from(0) == Approx(1.0).margin(1e-12));
}

TEST_CASE("surface metrics: a zero-area face nearest to a sample lends the distance, not the normal", "[udc][metrics]") {
  // a: the unit square at z = 0; b: the square at z = 0.01 and a zero-area needle on z = 0 along
  // y = 0.5, the closest part of b for a's samples with |y - 0.5| < 0.01.
  const TriMesh a = make_mesh({{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0}}, {{0, 1, 2}, {0, 2, 3}});
  const TriMesh b = make_mesh({{0, 0, 0.01}, {1, 0, 0.01}, {1, 1, 0.01}, {0, 1, 0.01}, {0, 0.5, 0}, {1, 0.5, 0}, {0.5, 0.5, 0}},
                              {{0, 1, 2}, {0, 2, 3}, {4, 5, 6}});
  const int n = 20000;
  const SurfaceComparison s = compare_surfaces(a, b, n, 3, {0.005});
  const ChamferResult c = chamfer_point_to_surface(a, b, n, 3);
  REQUIRE(s.chamfer.l1_ab == c.l1_ab);  // distances still to the whole surface, needle included
  REQUIRE(s.chamfer.l1_ab < 0.01);      // ... which some samples are nearer to than to the square
  REQUIRE(s.skipped == 0);              // the needle has no normal: the square's is used
  REQUIRE(s.nc_ab == Approx(1.0).margin(1e-12));
  REQUIRE(s.nc_ba == Approx(1.0).margin(1e-12));
}

TEST_CASE("surface metrics: the round trip's NC breakdown JSON has one row per distance bin and adds up to 1 - NC",
          "[udc][metrics]") {
  const RoundTripResult r = roundtrip(box({-0.3, 0.1, 0.2}, {0.7, 0.8, 0.5}), 32, 5000, 3);
  const nlohmann::json j = nc_breakdown_json(r);
  REQUIRE(j["distance_edges_cells"].size() == 2);
  REQUIRE(j["distance_edges_cells"][0].get<double>() == Approx(0.5));
  REQUIRE(j["cos_edges"].size() == 3);
  double loss = 0, share = 0;
  for (const char* dir : {"input_to_output", "output_to_input"})
    for (int d = 0; d < 3; ++d) {
      REQUIRE(j[dir]["loss"][d].size() == size_t(kNcCosBins));
      for (int c = 0; c < kNcCosBins; ++c) loss += j[dir]["loss"][d][c].get<double>(), share += j[dir]["share"][d][c].get<double>();
    }
  REQUIRE(loss == Approx(1 - r.nc()).margin(1e-12));
  REQUIRE(share == Approx(2.0).margin(1e-12));
}

TEST_CASE("surface metrics: closest_face finds the face the point lies over", "[udc][metrics]") {
  const TriMesh a = box({0, 0, 0}, {1, 1, 1});
  const SurfaceDistance sd(a);
  int32_t f = -7;
  REQUIRE(sd.closest_face({0.5, 0.5, -0.25}, &f) == Approx(0.0625));
  REQUIRE((f == 0 || f == 1));  // the two triangles of z = 0
  REQUIRE(sd.distance_squared({0.5, 0.5, -0.25}) == Approx(0.0625));
  const TriMesh empty = make_mesh({}, {});
  const SurfaceDistance se(empty);
  REQUIRE(std::isinf(se.closest_face({0, 0, 0}, &f)));
  REQUIRE(f == -1);
}

TEST_CASE("mesh quality: one triangle, a three-sheet edge, two tetrahedra on one vertex", "[udc][metrics]") {
  const MeshQuality one = mesh_quality(make_mesh({{0, 0, 0}, {1, 0, 0}, {0, 1, 0}}, {{0, 1, 2}}));
  REQUIRE(one.edges == 3);
  REQUIRE(one.boundary_edges == 3);
  REQUIRE(one.components == 1);
  REQUIRE(one.non_manifold_edges == 0);
  REQUIRE(one.non_manifold_vertices == 0);
  REQUIRE(one.consistently_oriented());

  // Three triangles on the edge (0, 1).
  const MeshQuality three = mesh_quality(make_mesh({{0, 0, 0}, {1, 0, 0}, {0.5, 1, 0}, {0.5, 0, 1}, {0.5, -1, -1}},
                                                   {{0, 1, 2}, {1, 0, 3}, {0, 1, 4}}));
  REQUIRE(three.non_manifold_edges == 1);
  REQUIRE(three.non_manifold_vertices == 0);
  REQUIRE(three.boundary_edges == 6);
  REQUIRE(three.components == 1);

  // Two closed tetrahedra touching at vertex 0.
  std::vector<Tri> f;
  add_tet(f, 0, 1, 2, 3);
  add_tet(f, 0, 4, 5, 6);
  const TriMesh two = make_mesh({{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {0, 0, 1}, {-1, 0, 0}, {0, -1, 0}, {0, 0, -1}}, f);
  const MeshQuality q = mesh_quality(two);
  REQUIRE(q.non_manifold_vertices == 1);
  REQUIRE(q.non_manifold_edges == 0);
  REQUIRE(q.boundary_edges == 0);
  REQUIRE(q.edges == 12);
  REQUIRE(q.components == 1);  // connected through the shared vertex
  REQUIRE(q.consistently_oriented());

  // One face flipped: its 3 edges are traversed twice in the same direction.
  TriMesh bad = two;
  std::swap(bad.faces[0][1], bad.faces[0][2]);
  REQUIRE(mesh_quality(bad).inconsistent_edges == 3);
  // Two separate triangles, one of them degenerate (repeated index: ignored).
  const MeshQuality sep = mesh_quality(
      make_mesh({{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {5, 0, 0}, {6, 0, 0}, {5, 1, 0}}, {{0, 1, 2}, {3, 4, 5}, {3, 3, 4}}));
  REQUIRE(sep.components == 2);
  REQUIRE(sep.boundary_edges == 6);
}
