// Procedural furniture: valid closed parts with outward winding, seeded, varied.
#include <catch2/catch.hpp>
#include <map>

#include "train/synth.h"
#include "signed_volume.h"

using namespace genudc;

namespace {

// Every directed edge appears once and its reverse once: closed, consistently oriented parts.
bool closed_and_oriented(const TriMesh& m) {
  std::map<std::pair<int, int>, int> directed;
  for (const Tri& f : m.faces)
    for (int k = 0; k < 3; ++k) directed[{f[k], f[(k + 1) % 3]}]++;
  for (const auto& [e, n] : directed)
    if (n != 1 || directed.count({e.second, e.first}) == 0 || directed.at({e.second, e.first}) != 1) return false;
  return true;
}

}  // namespace

TEST_CASE("synth: primitives are closed with outward winding and the right volume", "[train][synth]") {
  TriMesh box;
  add_box(box, {0, 0, 0}, {1, 2, 3});
  REQUIRE(box.faces.size() == 12);
  REQUIRE(closed_and_oriented(box));
  REQUIRE(udc_test::signed_volume(box) == Approx(6.0));
  TriMesh cyl;
  add_cylinder(cyl, {1, 0, 0}, 2, 2.0, 0.5, 64);
  REQUIRE(closed_and_oriented(cyl));
  // Inscribed 64-gon area: 0.5 * 64 * r^2 * sin(2 pi / 64).
  REQUIRE(udc_test::signed_volume(cyl) == Approx(2.0 * 0.5 * 64 * 0.25 * std::sin(2 * 3.14159265358979 / 64)).epsilon(1e-9));
  REQUIRE_THROWS(add_cylinder(cyl, {0, 0, 0}, 3, 1, 1, 8));
}

TEST_CASE("synth: every category gives valid, seeded, varied shapes on the floor", "[train][synth]") {
  for (const std::string& cat : synth_categories()) {
    INFO(cat);
    std::vector<double> heights;
    for (int i = 0; i < 12; ++i) {
      TriMesh m = synth_shape_indexed(cat, 42, i);
      REQUIRE(m.faces.size() >= 24);
      REQUIRE(closed_and_oriented(m));
      REQUIRE(udc_test::signed_volume(m) > 0);
      double ymin = 1e9, ymax = -1e9, xext = 0;
      for (const Vec3d& v : m.vertices) {
        ymin = std::min(ymin, v[1]);
        ymax = std::max(ymax, v[1]);
        xext = std::max(xext, std::abs(v[0]));
      }
      REQUIRE(ymin == Approx(0.0).margin(1e-12));
      REQUIRE(ymax > 0.3);
      REQUIRE(ymax < 2.5);
      REQUIRE(xext < 1.5);
      heights.push_back(ymax);
      TriMesh again = synth_shape_indexed(cat, 42, i);
      REQUIRE(again.vertices == m.vertices);
      REQUIRE(again.faces == m.faces);
    }
    std::sort(heights.begin(), heights.end());
    REQUIRE(heights.back() - heights.front() > 0.02);  // proportions vary across the dataset
    REQUIRE(synth_shape_indexed(cat, 43, 0).vertices != synth_shape_indexed(cat, 42, 0).vertices);
  }
  Rng rng(1);
  REQUIRE_THROWS_WITH(synth_shape("sofa", rng), Catch::Contains("unknown category 'sofa'") && Catch::Contains("chair"));
}
