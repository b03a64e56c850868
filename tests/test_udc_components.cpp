// Components of UDC surfaces and meshes: counts and areas on fitted unions of separate boxes, the grid
// and mesh views agreeing, and the removal of small pieces.
#include <catch2/catch.hpp>

#include <algorithm>

#include "train/synth.h"
#include "udc/components.h"
#include "udc/extract.h"
#include "udc/fit.h"

using namespace genudc;

namespace {

// A big box and a small one far apart, fitted at X with grid units = input units (scale 1).
UdcGrid two_boxes(int X, double small_side) {
  TriMesh m;
  add_box(m, {2.3, 2.3, 2.3}, {12.7, 10.6, 12.4});
  add_box(m, {16.2, 16.2, 16.2}, {16.2 + small_side, 16.2 + small_side, 16.2 + small_side});
  UdcTransform t;  // identity: the mesh is already in grid units
  return fit_udc_with(m, X, t);
}

std::vector<double> sorted(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v;
}

}  // namespace

TEST_CASE("components: two separate boxes are two components with their surface areas", "[udc][components]") {
  const UdcGrid g = two_boxes(21, 1.7);
  const Components c = grid_components(g);
  REQUIRE(c.area.size() == 2);
  const std::vector<double> a = sorted(c.area);
  const double small = 6 * 1.7 * 1.7, big = 2 * (10.4 * 8.3 + 10.4 * 10.1 + 8.3 * 10.1);
  CHECK(a[0] == Approx(small).epsilon(0.1));
  CHECK(a[1] == Approx(big).epsilon(0.05));
  CHECK(c.small_area_fraction(0.05) == Approx(a[0] / (a[0] + a[1])));
  CHECK(c.small_area_fraction(0.01) == 0.0);
  // The extracted mesh (shared vertices) has the same components and areas.
  const Components m = mesh_components(extract_mesh(g));
  REQUIRE(m.area.size() == 2);
  const std::vector<double> b = sorted(m.area);
  CHECK(b[0] == Approx(a[0]).epsilon(1e-9));
  CHECK(b[1] == Approx(a[1]).epsilon(1e-9));
}

TEST_CASE("components: removing small pieces keeps the large one untouched", "[udc][components]") {
  UdcGrid g = two_boxes(21, 1.7);
  const UdcGrid before = g;
  std::vector<int32_t> label;
  const Components c = grid_components(g, &label);
  const int big = c.area[0] > c.area[1] ? 0 : 1;
  REQUIRE(remove_small_components(g, 0.05) > 0);
  const Components after = grid_components(g);
  REQUIRE(after.area.size() == 1);
  CHECK(after.area[0] == Approx(c.area[size_t(big)]).epsilon(1e-12));
  for (size_t e = 0; e < g.F.size(); ++e)  // exactly the small component's quads went
    REQUIRE(g.F[e] == ((label[e] == big) || (before.F[e] && label[e] < 0) ? before.F[e] : 0));
  REQUIRE(remove_small_components(g, 0.05) == 0);  // idempotent
  UdcGrid empty = make_empty_grid(5);
  CHECK(grid_components(empty).area.empty());
  CHECK(grid_components(empty).small_area_fraction(0.05) == 0.0);
  CHECK(remove_small_components(empty, 0.05) == 0);
}
