// Vertex optimisation against the input mesh (udc/optimize_v.h): the loss never rises above the fit's,
// F is untouched, every vertex stays inside its cube, runs repeat bit for bit, bad options are refused.
#include <catch2/catch.hpp>
#include <cmath>
#include <stdexcept>

#include "udc/fit.h"
#include "udc/mesh_io.h"
#include "udc/optimize_v.h"
#include "udc/roundtrip.h"
#include "udc_test_util.h"

using namespace genudc;

namespace {

// A bundled chair with thin plates and bars, where the QEF vertex of the exact fit is far from the best.
TriMesh chair() { return read_mesh(udc_test::mesh_dir() + "/cc0_143_chair.obj"); }

VertexOptimizeOptions small_options() {
  VertexOptimizeOptions o;
  o.rounds = 4;
  o.samples = 4000;
  return o;
}

}  // namespace

TEST_CASE("optimize_v: the loss falls below the fit's, F is unchanged, vertices stay inside their cubes", "[udc][optimize_v]") {
  const TriMesh mesh = chair();
  const int X = 32;
  const UdcGrid fitted = fit_udc(mesh, X);
  UdcGrid grid = fitted;
  const VertexOptimizeStats s = optimize_vertices(mesh, grid, small_options());
  CHECK(s.loss_kept <= s.loss_fit);
  CHECK(s.loss_kept < 0.97 * s.loss_fit);  // this chair's fit is far from the optimum
  CHECK(s.kept_round > 0);
  CHECK(grid.F == fitted.F);
  const size_t nc = grid.cells();
  size_t moved = 0;
  for (int i = 0; i < X; ++i)
    for (int j = 0; j < X; ++j)
      for (int k = 0; k < X; ++k) {
        const size_t cube = grid.at(0, i, j, k);
        const bool used = cube_has_vertex(grid.F.data(), X, i, j, k);
        for (int a = 0; a < 3; ++a) {
          const float v = grid.V[size_t(a) * nc + cube];
          if (!used) {
            REQUIRE(v == fitted.V[size_t(a) * nc + cube]);  // cubes without a vertex keep the fit's 0.5
            continue;
          }
          REQUIRE(v >= float(kFitInset));
          REQUIRE(v <= float(1.0 - kFitInset));
          moved += v != fitted.V[size_t(a) * nc + cube];
        }
      }
  CHECK(moved > 100);
  // What the loss stands for: the round trip's normal consistency rises.
  FitOptions fo;
  const RoundTripResult before = roundtrip(mesh, X, 20000, 1, {}, fo);
  fo.optimize_rounds = 4;
  const RoundTripResult after = roundtrip(mesh, X, 20000, 1, {}, fo);
  CHECK(after.nc() > before.nc() + 0.005);
}

TEST_CASE("optimize_v: the same seed gives the same vertices, another seed others", "[udc][optimize_v]") {
  const TriMesh mesh = chair();
  const UdcGrid fitted = fit_udc(mesh, 32);
  UdcGrid a = fitted, b = fitted, c = fitted;
  VertexOptimizeOptions o = small_options();
  optimize_vertices(mesh, a, o);
  optimize_vertices(mesh, b, o);
  CHECK(a.V == b.V);
  o.seed += 7;
  optimize_vertices(mesh, c, o);
  CHECK(a.V != c.V);
  // Through the fit: FitOptions::optimize_rounds runs the same thing with the default settings.
  FitOptions fo;
  fo.optimize_rounds = 2;
  CHECK(fit_udc(mesh, 32, nullptr, fo).V == fit_udc(mesh, 32, nullptr, fo).V);
  CHECK(fit_udc(mesh, 32, nullptr, fo).F == fitted.F);
}

TEST_CASE("optimize_v: bad options are refused, zero rounds and an empty grid change nothing", "[udc][optimize_v]") {
  const TriMesh mesh = chair();
  const UdcGrid fitted = fit_udc(mesh, 16);
  auto bad = [&](auto set) {
    VertexOptimizeOptions o;
    set(o);
    UdcGrid g = fitted;
    CHECK_THROWS_AS(optimize_vertices(mesh, g, o), std::invalid_argument);
    CHECK(g.V == fitted.V);
  };
  bad([](VertexOptimizeOptions& o) { o.rounds = -1; });
  bad([](VertexOptimizeOptions& o) { o.steps = 0; });
  bad([](VertexOptimizeOptions& o) { o.samples = 0; });
  bad([](VertexOptimizeOptions& o) { o.distance_weight = -1; });
  bad([](VertexOptimizeOptions& o) { o.normal_weight = NAN; });
  bad([](VertexOptimizeOptions& o) { o.distance_weight = o.normal_weight = 0; });
  bad([](VertexOptimizeOptions& o) { o.step_cells = 0; });
  bad([](VertexOptimizeOptions& o) { o.step_cells = 0.6; });
  FitOptions fo;
  fo.optimize_rounds = -1;
  CHECK_THROWS_AS(fit_udc(mesh, 16, nullptr, fo), std::invalid_argument);

  VertexOptimizeOptions zero;
  zero.rounds = 0;
  UdcGrid g = fitted;
  optimize_vertices(mesh, g, zero);
  CHECK(g.V == fitted.V);
  UdcGrid empty = make_empty_grid(8);
  const std::vector<float> v0 = empty.V;
  optimize_vertices(mesh, empty);
  CHECK(empty.V == v0);
}
