// Winograd F(2x2x2, 3x3x3) forward and backward-data (both ISAs, forced through winograd_fwd /
// winograd_bwd_data) against the double reference over an edge sweep: extents odd and even down to 1
// (the tiles' tails), channels off the vector (zero-padded transform columns), N 1 .. 3, bias or
// none, += into a non-zero gx and the overwrite; the same bits on 1 and 2 threads and from the
// upsampled packing as from upsampling first.
//
// Tolerance: Winograd rounds in its transforms too: the input transform sums 8 terms per position,
// the weights' grow to (3/2)^3 |w|, and the output transform sums 27 positions, so the error bound
// scales like the direct kernel's sqrt(Cin * 27) * max|x| * max|w| * eps with a larger constant:
// kTolFactor; the measured max error / (sqrt(Cin * 27) max|x| max|w| eps) is 4.6 at most over this sweep.
#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>
#include <vector>

#include "tensor/cpu.h"
#include "tensor/kernels/conv3d.h"
#include "tensor/kernels/winograd.h"
#include "tensor/ops/resample_ref.h"
#include "test_kernels_util.h"
#include "winograd_test_util.h"

using namespace genudc;
using namespace genudc::testing;

namespace {

constexpr double kTolFactor = 8.0;

// max |got - want| <= kTolFactor * sqrt(sum_channels * 27) * max|src| * max|w| * eps (NaN fails)
void check_close(const std::vector<float>& got, const std::vector<double>& want, int sum_channels, double src_max,
                 double w_max) {
  REQUIRE(got.size() == want.size());
  const double tol = kTolFactor * std::sqrt(27.0 * sum_channels) * src_max * w_max * std::numeric_limits<float>::epsilon();
  const double err = max_error(got, want);
  INFO("max error " << err << ", tolerance " << tol);
  CHECK(err <= tol);
}

void check_case(const WinogradCase& c, Rng& rng) {
  const Conv3dShape& s = c.s;
  INFO(winograd_case_name(c));
  const WinogradOperands o = winograd_operands(c, rng);
  const auto &x = o.x, &w = o.w, &b = o.b, &gy = o.gy, &gx0 = o.gx0;
  const double bias_max = c.bias ? max_abs(b) : 0.0;
  for (Isa isa : isas_here()) {
    INFO(isa_name(isa));
    std::vector<float> y(o.y_ref.size(), NAN);
    REQUIRE(winograd_fwd(isa, s, x.data(), w.data(), c.bias ? b.data() : nullptr, y.data()));
    check_close(y, o.y_ref, s.Cin, max_abs(x) + bias_max, max_abs(w));
    auto gx = gx0;
    REQUIRE(winograd_bwd_data(isa, s, gy.data(), w.data(), gx.data()));
    check_close(gx, o.gx_ref, s.Cout, max_abs(gy) + max_abs(gx0), max_abs(w));
    std::vector<float> gx_stored(x.size(), NAN);
    REQUIRE(winograd_bwd_data(isa, s, gy.data(), w.data(), gx_stored.data(), true));
    check_close(gx_stored, o.gx_new, s.Cout, max_abs(gy), max_abs(w));
  }
}

}  // namespace

TEST_CASE("kernels winograd: against the double reference over the edge sweep", "[kernels][winograd]") {
  Rng rng(31);
  for (const WinogradCase& c : winograd_edge_cases()) check_case(c, rng);
}

TEST_CASE("kernels winograd: refuses what it does not compute, touching nothing", "[kernels][winograd]") {
  std::vector<float> buf(4096, 1.f), out(4096, 2.f);
  for (const Conv3dShape& s : {Conv3dShape{1, 4, 4, 4, 4, 4, 1, 1, 0}, Conv3dShape{1, 4, 4, 4, 4, 4, 3, 2, 1},
                               Conv3dShape{1, 4, 4, 4, 4, 4, 3, 1, 0}}) {
    CHECK_FALSE(winograd_fwd(best_isa(), s, buf.data(), buf.data(), nullptr, out.data()));
    CHECK_FALSE(winograd_bwd_data(best_isa(), s, buf.data(), buf.data(), out.data()));
    CHECK_FALSE(winograd_takes(s));
  }
  // the forward with few outputs takes it, its backward-data (winograd_takes) does not
  CHECK(winograd_fwd_takes(Conv3dShape{8, 32, 8, 8, 8, 8, 3, 1, 1}));
  CHECK_FALSE(winograd_takes(Conv3dShape{8, 32, 8, 8, 8, 8, 3, 1, 1}));
  CHECK_FALSE(winograd_fwd_takes(Conv3dShape{8, 16, 8, 8, 8, 8, 3, 1, 1}));
  // up = 2 needs even extents
  CHECK_FALSE(winograd_fwd(best_isa(), Conv3dShape{1, 4, 4, 5, 4, 4, 3, 1, 1}, buf.data(), buf.data(), nullptr,
                           out.data(), 2));
  CHECK(out == std::vector<float>(4096, 2.f));
}

TEST_CASE("kernels winograd: same bits on 1 and 2 threads, and upsampled while packed as upsampled first",
          "[kernels][winograd]") {
  Rng rng(33);
  for (const Conv3dShape& s : winograd_thread_shapes()) {
    const size_t nx = size_t(s.N) * s.Cin * s.D * s.H * s.W, ny = size_t(s.N) * s.Cout * s.D * s.H * s.W;
    const auto x = random_vec<float>(nx, rng), w = random_vec<float>(size_t(s.Cout) * s.Cin * 27, rng);
    const auto b = random_vec<float>(s.Cout, rng), gy = random_vec<float>(ny, rng);
    for (Isa isa : isas_here()) {
      INFO(isa_name(isa));
      auto fwd = [&](float* y) { return winograd_fwd(isa, s, x.data(), w.data(), b.data(), y); };
      auto bwd = [&](float* gx) { return winograd_bwd_data(isa, s, gy.data(), w.data(), gx); };
      CHECK(winograd_outputs_on(1, ny, nx, fwd, bwd) == winograd_outputs_on(2, ny, nx, fwd, bwd));
    }
    if (s.D % 2 || s.H % 2 || s.W % 2) continue;
    // s on the upsampled grid: x taken as the low-resolution grid
    const size_t nlow = nx / 8;
    std::vector<float> up(nx), y_up(ny), y_packed(ny, NAN);
    upsample2x_fwd_ref<float>(int64_t(s.N) * s.Cin, s.D / 2, s.H / 2, s.W / 2, x.data(), up.data());
    REQUIRE(nlow * 8 == nx);
    for (Isa isa : isas_here()) {
      REQUIRE(winograd_fwd(isa, s, up.data(), w.data(), b.data(), y_up.data()));
      REQUIRE(winograd_fwd(isa, s, x.data(), w.data(), b.data(), y_packed.data(), 2));
      CHECK(y_packed == y_up);
    }
  }
}
