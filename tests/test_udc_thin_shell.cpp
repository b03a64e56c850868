// Thin shells in the fit (FitOptions::thin_shell_cells, udc/thin_shell.h): a shell thinner than a
// cell round-trips as one closed sheet, thick parts and curved silhouettes are left exactly as the
// plain fit leaves them, and the extraction still re-fits to the same F.
#include <catch2/catch.hpp>
#include <cmath>

#include "udc/extract.h"
#include "udc/fit.h"
#include "udc/mesh_io.h"
#include "udc/roundtrip.h"
#include "udc_test_util.h"

using namespace genudc;

namespace {

// Appends a UV sphere of radius r around the origin (stacks x slices), wound outward or inward.
void add_sphere(TriMesh& m, double r, int stacks, int slices, bool outward) {
  const int32_t base = int32_t(m.vertices.size());
  const double pi = std::acos(-1.0);
  m.vertices.push_back({0, 0, r});
  for (int i = 1; i < stacks; ++i)
    for (int j = 0; j < slices; ++j) {
      const double th = pi * i / stacks, ph = 2 * pi * j / slices + 0.37;  // off the grid's symmetry
      m.vertices.push_back({r * std::sin(th) * std::cos(ph), r * std::sin(th) * std::sin(ph), r * std::cos(th)});
    }
  m.vertices.push_back({0, 0, -r});
  const int32_t south = int32_t(m.vertices.size()) - 1;
  auto ring = [&](int i, int j) { return base + 1 + (i - 1) * slices + (j % slices); };
  auto tri = [&](int32_t a, int32_t b, int32_t c) { m.faces.push_back(outward ? Tri{a, b, c} : Tri{a, c, b}); };
  for (int j = 0; j < slices; ++j) {
    tri(base, ring(1, j), ring(1, j + 1));
    tri(south, ring(stacks - 1, j + 1), ring(stacks - 1, j));
    for (int i = 1; i + 1 < stacks; ++i) {
      tri(ring(i, j), ring(i + 1, j), ring(i + 1, j + 1));
      tri(ring(i, j), ring(i + 1, j + 1), ring(i, j + 1));
    }
  }
}

FitOptions thin(double cells) {
  FitOptions o;
  o.thin_shell_cells = cells;
  return o;
}

}  // namespace

TEST_CASE("thin shell: a spherical shell 0.4 cell thick round-trips as one closed sheet", "[udc][fit][thin]") {
  // At 32^3 the diameter 2 spans 29 cells: 0.4 cell = 0.4 / 14.5 units.
  TriMesh m;
  m.source = "<thin spherical shell>";
  add_sphere(m, 1.0, 24, 48, true);
  add_sphere(m, 1.0 - 0.4 / 14.5, 24, 48, false);
  const RoundTripResult off = roundtrip(m, 32, 20000, 5);
  const RoundTripResult on = roundtrip(m, 32, 20000, 5, {}, thin(1.0));
  INFO("off: NC " << off.nc() << " CD " << off.l1_cells() << " bnd " << off.quality.boundary_edges << " n.m. "
                  << off.quality.non_manifold_edges << "; on: NC " << on.nc() << " CD " << on.l1_cells() << " bnd "
                  << on.quality.boundary_edges << " n.m. " << on.quality.non_manifold_edges);
  // The plain fit mixes one-sheet and two-sheet regions: terraces and non-manifold edges (3112).
  const int64_t bad_off = off.quality.boundary_edges + off.quality.non_manifold_edges;
  const int64_t bad_on = on.quality.boundary_edges + on.quality.non_manifold_edges;
  REQUIRE(bad_off > 1000);
  // Moved onto the mid-surface: one sphere, half the thickness from either side. The two collapsed
  // sheets still lie a hair apart in places, where a node plane between them splits a line (80 edges).
  REQUIRE(bad_on * 20 < bad_off);
  REQUIRE(on.quality.components == 1);
  REQUIRE(on.nc() > 0.99);
  REQUIRE(on.nc() > off.nc() + 0.02);
  REQUIRE(on.l1_cells() < 0.25);
  REQUIRE(on.f_half_cell() > 0.99);
}

TEST_CASE("thin shell: thick parts and curved silhouettes are left as the exact fit leaves them", "[udc][fit][thin]") {
  TriMesh m;
  m.source = "<sphere and box>";
  add_sphere(m, 1.0, 20, 40, true);
  const int32_t b = int32_t(m.vertices.size());  // a box 0.2 x 0.3 x 0.4 (3 to 6 cells) beside it
  for (int c = 0; c < 8; ++c) m.vertices.push_back({c & 1 ? 1.3 : 1.1, c & 2 ? 0.3 : 0.0, c & 4 ? 0.4 : 0.0});
  for (const Tri& t : std::vector<Tri>{{0, 2, 1}, {1, 2, 3}, {4, 5, 6}, {5, 7, 6}, {0, 1, 4}, {1, 5, 4},
                                       {2, 6, 3}, {3, 6, 7}, {0, 4, 2}, {2, 4, 6}, {1, 3, 5}, {3, 7, 5}})
    m.faces.push_back({b + t[0], b + t[1], b + t[2]});
  for (int X : {32, 64}) {
    FitStats st;
    const UdcGrid exact = fit_udc(m, X);
    const UdcGrid g = fit_udc(m, X, &st, thin(1.0));
    INFO("X " << X << ": votes " << st.thin_votes << " moved " << st.thin_moved);
    REQUIRE(st.thin_votes == 0);
    REQUIRE(st.thin_moved == 0);
    REQUIRE(g.F == exact.F);
    REQUIRE(g.V == exact.V);
  }
}

TEST_CASE("thin shell: the extraction re-fits to the same F on every bundled mesh", "[udc][fit][thin]") {
  UdcGrid g, refit;
  int64_t moved = 0;
  for (const std::string& f : udc_test::bundled_meshes()) {
    INFO(f);
    const TriMesh m = read_mesh(f);
    FitStats st;
    fit_udc_into(m, 64, normalization_for(m, 64), g, &st, thin(1.0));
    moved += st.thin_moved;
    fit_udc_into(extract_mesh(g, {}), 64, g.transform, refit);  // the exact fit of the extraction
    REQUIRE(refit.F == g.F);
  }
  REQUIRE(moved > 0);  // the chairs' thin backrests and seats were moved
}
