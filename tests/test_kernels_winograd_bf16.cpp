// Winograd F(2x2x2, 3x3x3) in bf16 (winograd_fwd_bf16 / winograd_bwd_data_bf16) against the double
// reference on the fp32 operands over the fp32 Winograd test's edge sweep: extents odd and even down to
// 1, channel tails, N 1 .. 3, bias or none, += into a non-zero gx and the overwrite; the same bits on 1
// and 2 threads; refused shapes touch nothing. Skipped, with a warning, without AVX512-BF16.
//
// Tolerance. The kernel rounds V = B^T d B and U = G g G^T (fp32) to bf16, each by at most u = 2^-8
// relative, so each of the products V[c][pos] U[c][pos] of M[pos] = sum_c V U is off by at most
// (2u + u^2) |V U|, and an output y = sum_pos a[pos] M[pos] (a = 0, +-1, 27 positions non-zero) sums
// 27 Cin such errors. The roundings are independent with signs at random, so the sum grows like
// sqrt(27 Cin) (the worst case, 27 Cin, would let a wrong pairing of channels pass): with |V| <= 8
// max|x| and |U| <= 27/8 max|w| (the transforms' row sums) the error is kTolFactor u sqrt(27 Cin)
// max|x| max|w|, the constant measured: the worst error / (u sqrt(27 Cin) max|x| max|w|) over this
// sweep is 1.54 (1.96 with an earlier draw), and a wrong pairing or tap would be off by about |y|
// itself: 85 units rms here.
#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <vector>

#include "tensor/cpu.h"
#include "tensor/kernels/conv3d.h"
#include "tensor/kernels/winograd.h"
#include "bf16_test_util.h"
#include "test_kernels_util.h"
#include "winograd_test_util.h"

using namespace genudc;
using namespace genudc::testing;

namespace {

constexpr double kTolFactor = 4.0;
const double kU = std::ldexp(1.0, -8);  // bf16 unit roundoff

// max |got - want| <= kTolFactor u sqrt(27 sum_channels) max|src| max|w| (+ fp32 noise on what got
// held before); NaN fails.
void check_close(const std::vector<float>& got, const std::vector<double>& want, int sum_channels, double src_max,
                 double w_max, double before_max = 0.0) {
  REQUIRE(got.size() == want.size());
  const double unit = kU * std::sqrt(27.0 * sum_channels) * src_max * w_max;
  const double tol = kTolFactor * unit + 1e-6 * (1.0 + before_max);
  const double err = max_error(got, want);
  INFO("max error " << err << ", tolerance " << tol << ", error / (u sqrt(27 C) max|src| max|w|) " << err / unit);
  CHECK(err <= tol);
}

void check_case(const WinogradCase& c, Rng& rng) {
  const Conv3dShape& s = c.s;
  INFO(winograd_case_name(c));
  const WinogradOperands o = winograd_operands(c, rng);
  const auto &x = o.x, &w = o.w, &b = o.b, &gy = o.gy, &gx0 = o.gx0;
  std::vector<float> y(o.y_ref.size(), NAN);  // forward: overwrites
  REQUIRE(winograd_fwd_bf16(s, x.data(), w.data(), c.bias ? b.data() : nullptr, y.data()));
  check_close(y, o.y_ref, s.Cin, max_abs(x), max_abs(w), c.bias ? max_abs(b) : 0.0);
  auto gx = gx0;  // backward-data: accumulates
  REQUIRE(winograd_bwd_data_bf16(s, gy.data(), w.data(), gx.data()));
  check_close(gx, o.gx_ref, s.Cout, max_abs(gy), max_abs(w), max_abs(gx0));
  std::vector<float> gx_stored(x.size(), NAN);  // and overwrites
  REQUIRE(winograd_bwd_data_bf16(s, gy.data(), w.data(), gx_stored.data(), true));
  check_close(gx_stored, o.gx_new, s.Cout, max_abs(gy), max_abs(w));
}

}  // namespace

TEST_CASE("kernels winograd bf16: against the double reference over the edge sweep, 128 -> 64",
          "[kernels][winograd][bf16]") {
  if (!bf16_here()) return;
  Rng rng(41);
  for (const WinogradCase& c : winograd_edge_cases()) check_case(c, rng);
  check_case({{1, 128, 64, 6, 6, 6, 3, 1, 1}, false}, rng);
}

TEST_CASE("kernels winograd bf16: refuses what it does not compute, touching nothing", "[kernels][winograd][bf16]") {
  std::vector<float> buf(4096, 1.f), out(4096, 2.f);
  for (const Conv3dShape& s : {Conv3dShape{1, 4, 4, 4, 4, 4, 1, 1, 0}, Conv3dShape{1, 4, 4, 4, 4, 4, 3, 2, 1},
                               Conv3dShape{1, 4, 4, 4, 4, 4, 3, 1, 0}}) {
    CHECK_FALSE(winograd_fwd_bf16(s, buf.data(), buf.data(), nullptr, out.data()));
    CHECK_FALSE(winograd_bwd_data_bf16(s, buf.data(), buf.data(), out.data()));
    CHECK_FALSE(winograd_bwd_data_bf16(s, buf.data(), buf.data(), out.data(), true));
    CHECK_FALSE(winograd_bf16_takes(s));
  }
  CHECK(out == std::vector<float>(4096, 2.f));
}

TEST_CASE("kernels winograd bf16: same bits on 1, 2 and 3 threads, and dispatched by Precision",
          "[kernels][winograd][bf16]") {
  if (!bf16_here()) return;
  Rng rng(43);
  for (const Conv3dShape& s : winograd_thread_shapes()) {
    const size_t nx = size_t(s.N) * s.Cin * s.D * s.H * s.W, ny = size_t(s.N) * s.Cout * s.D * s.H * s.W;
    const auto x = random_vec<float>(nx, rng), w = random_vec<float>(size_t(s.Cout) * s.Cin * 27, rng);
    const auto b = random_vec<float>(s.Cout, rng), gy = random_vec<float>(ny, rng);
    auto fwd = [&](float* y) { return winograd_fwd_bf16(s, x.data(), w.data(), b.data(), y); };
    auto bwd = [&](float* gx) { return winograd_bwd_data_bf16(s, gy.data(), w.data(), gx); };
    const std::vector<float> out = winograd_outputs_on(1, ny, nx, fwd, bwd);
    CHECK(out == winograd_outputs_on(2, ny, nx, fwd, bwd));
    CHECK(out == winograd_outputs_on(3, ny, nx, fwd, bwd));  // blocks taken out of order (test_kernels_winograd.cpp)
    if (!winograd_bf16_takes(s)) continue;
    auto dispatched_fwd = [&](float* y) { return conv3d_fwd(s, x.data(), w.data(), b.data(), y, Precision::bf16), true; };
    auto dispatched_bwd = [&](float* gx) { return conv3d_bwd_data(s, gy.data(), w.data(), gx, Precision::bf16), true; };
    CHECK(winograd_outputs_on(2, ny, nx, dispatched_fwd, dispatched_bwd) == out);  // conv3d_* ran this kernel
  }
}
