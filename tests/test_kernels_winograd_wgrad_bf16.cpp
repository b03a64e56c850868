// The bf16 Winograd F(2x2x2, 3x3x3) backward-weights (winograd_wgrad_bf16, tensor/kernels/winograd_wgrad.h)
// against the double reference over the edge sweep of the fp32 one (extents 1, 2, 3, 5, 7, 9: odd ones
// end in a half-outside tile; channels not multiples of 16; N 1..3; odd tile counts per block, whose
// last pair has one tile), += into non-zero gw:
//   exact:    small integers (every X~, dY~ exact in bf16, every sum exact in fp32) give the reference's
//             bits: the tiles, pairs, positions and channels all meet where they should;
//   rounded:  random operands within the bf16 rounding bound (bf16_wgrad_tol);
// NaN kept, refused shapes untouched, the dispatched entry point, the same bits on 1 and 2 threads.
// AVX512-BF16 only; elsewhere the cases skip.
#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <string>
#include <vector>

#include "tensor/cpu.h"
#include "tensor/kernels/conv3d.h"
#include "tensor/kernels/winograd_wgrad.h"
#include "bf16_test_util.h"
#include "conv3d_test_util.h"
#include "test_kernels_util.h"

using namespace genudc;
using namespace genudc::testing;
using genudc::conv3d_detail::winograd_wgrad_bf16;

namespace {

// The bound of a gw entry's error, in units of sqrt(N * D * H * W) * max|x| * max|gy| * u, u = 2^-8 (bf16
// unit roundoff). X~ and dY~ are rounded once each, by at most u relative, independently and with mean
// zero (deviation u / sqrt(3)), so a product's error has deviation sqrt(2 / 3) u |X~| |dY~|, with
// |X~| <= 8 max|x| and |dY~| <= 8 max|gy| (B^T, A: row sums of |weights| 2 per axis). Over the
// N * D * H * W / 8 tiles and the 64 positions folded by G^T (sum of squared weights <= 1.5^3) gw's error
// has deviation sqrt(1.5^3 / 8) * sqrt(2 / 3) * 64 = 34 units at those worst-case magnitudes, about 1.4
// units for the uniform data here (X~ and dY~ near 0.2 of those bounds, root mean square); the fp32
// sums add below 1e-4 of a unit. Measured worst over these cases: 2.23 units (the direct bf16 kernel on
// the same operands: 1.03). The bound, 8 units, is ~6 of those deviations.
constexpr double kSlack = 8.0;
double bf16_wgrad_tol(const Conv3dShape& s, const std::vector<float>& x, const std::vector<float>& gy) {
  return kSlack * wgrad_error_unit(s, x, gy) * std::ldexp(1.0, -8);
}

struct Operands {
  std::vector<float> x, gy, gw0;
};

// Uniform operands; integer: rounded to -2 .. 2 (gw0 to -3 .. 3).
Operands operands(const Conv3dShape& s, Rng& rng, bool integer) {
  const size_t nx = size_t(s.N) * s.Cin * s.D * s.H * s.W, ny = size_t(s.N) * s.Cout * s.D * s.H * s.W;
  Operands o{random_vec<float>(nx, rng, -2.5, 2.5), random_vec<float>(ny, rng, -2.5, 2.5),
             random_vec<float>(size_t(s.Cout) * s.Cin * 27, rng, -3.5, 3.5)};
  if (integer)
    for (auto* v : {&o.x, &o.gy, &o.gw0})
      for (float& e : *v) e = std::round(e);
  return o;
}

std::vector<double> reference(const Conv3dShape& s, const Operands& o) {
  std::vector<double> xd(o.x.begin(), o.x.end()), gyd(o.gy.begin(), o.gy.end()), gwd(o.gw0.begin(), o.gw0.end());
  conv3d_bwd_weights_ref<double>(s, xd.data(), gyd.data(), gwd.data(), nullptr);
  return gwd;
}

// Integers, then random operands, added into gw0, against the double reference.
void check_winograd_bf16(const Conv3dShape& s, Rng& rng) {
  INFO(wgrad_case_name(s));
  const Operands e = operands(s, rng, true);
  auto gw = e.gw0;
  REQUIRE(winograd_wgrad_bf16(s, e.x.data(), e.gy.data(), gw.data()));
  CHECK(gw == to_float(reference(s, e)));
  const Operands r = operands(s, rng, false);
  gw = r.gw0;
  REQUIRE(winograd_wgrad_bf16(s, r.x.data(), r.gy.data(), gw.data()));
  GENUDC_CHECK_CLOSE(gw, to_float(reference(s, r)), bf16_wgrad_tol(s, r.x, r.gy), 0.0);
}

}  // namespace

TEST_CASE("kernels winograd wgrad bf16: odd and even extents 1 .. 9, channel tails, batches", "[kernels][bf16][winograd]") {
  if (!bf16_here()) return;
  Rng rng(101);
  const int extents[] = {1, 2, 3, 5, 7, 9};
  for (int d : extents)
    for (int w : extents) check_winograd_bf16(Conv3dShape{1 + (d + w) % 3, 16, 19, d, (d + w) % 4 + 1, w, 3, 1, 1}, rng);
  for (int c : {16, 17, 31, 33, 48, 50})  // channel tails on both sides, 1 .. 4 blocks (48: 3 vectors)
    check_winograd_bf16(Conv3dShape{2, c, 81 - c, 5, 4, 6, 3, 1, 1}, rng);
}

TEST_CASE("kernels winograd wgrad bf16: many tiles (blocks, chunks, an odd last block) and wide channels",
          "[kernels][bf16][winograd]") {
  if (!bf16_here()) return;
  Rng rng(102);
  check_winograd_bf16(Conv3dShape{3, 24, 40, 13, 10, 18, 3, 1, 1}, rng);  // 945 tiles: 8 blocks (the last 49), 2 chunks
  check_winograd_bf16(Conv3dShape{1, 130, 96, 6, 5, 7, 3, 1, 1}, rng);    // 9 and 6 blocks of channels
}

TEST_CASE("kernels winograd wgrad bf16: NaN stays NaN, refused shapes are untouched", "[kernels][bf16][winograd]") {
  if (!bf16_here()) return;
  Rng rng(103);
  const Conv3dShape s{1, 16, 16, 5, 5, 5, 3, 1, 1};
  Operands o = operands(s, rng, false);
  const uint32_t nan_bits = 0x7fffffffu;  // the largest payload: the rounding's carry must not reach the sign
  std::memcpy(&o.x[(3 * 5 + 2) * 25 + 2 * 5 + 2], &nan_bits, 4);  // channel 3, the centre cell
  auto gw = o.gw0;
  REQUIRE(winograd_wgrad_bf16(s, o.x.data(), o.gy.data(), gw.data()));
  for (int oc = 0; oc < s.Cout; ++oc)
    for (int c = 0; c < s.Cin; ++c)
      for (int k = 0; k < 27; ++k) {
        INFO("o " << oc << " c " << c << " k " << k);
        CHECK(std::isnan(gw[(oc * s.Cin + c) * 27 + k]) == (c == 3));
      }
  for (const Conv3dShape& r : {Conv3dShape{1, 8, 16, 4, 4, 4, 3, 1, 1}, Conv3dShape{1, 16, 15, 4, 4, 4, 3, 1, 1},
                               Conv3dShape{1, 16, 16, 4, 4, 4, 3, 2, 1}, Conv3dShape{1, 16, 16, 4, 4, 4, 3, 1, 0},
                               Conv3dShape{1, 16, 16, 4, 4, 4, 1, 1, 0}}) {
    INFO(wgrad_case_name(r) << " k" << r.K << " s" << r.stride << " p" << r.pad);
    const size_t nx = size_t(r.N) * r.Cin * r.D * r.H * r.W, ny = size_t(r.N) * r.Cout * r.OD() * r.OH() * r.OW();
    const std::vector<float> x(nx, 1.f), gy(ny, 1.f);
    std::vector<float> g(size_t(r.Cout) * r.Cin * r.K * r.K * r.K, 7.f);
    CHECK_FALSE(winograd_wgrad_bf16(r, x.data(), gy.data(), g.data()));
    CHECK(g == std::vector<float>(g.size(), 7.f));
  }
}

TEST_CASE("kernels winograd wgrad bf16: dispatched by Precision with gb, same bits on 1 and 2 threads",
          "[kernels][bf16][winograd]") {
  if (!bf16_here()) return;
  Rng rng(104);
  for (const Conv3dShape& s : {Conv3dShape{2, 32, 32, 9, 8, 10, 3, 1, 1}, Conv3dShape{3, 24, 40, 13, 10, 18, 3, 1, 1}}) {
    INFO(wgrad_case_name(s));
    const Operands o = operands(s, rng, false);
    std::vector<float> gw1(o.gw0.size(), 0.f), gw2 = gw1;
    const int saved = num_threads();
    set_num_threads(1);
    REQUIRE(winograd_wgrad_bf16(s, o.x.data(), o.gy.data(), gw1.data()));
    set_num_threads(2);
    REQUIRE(winograd_wgrad_bf16(s, o.x.data(), o.gy.data(), gw2.data()));
    set_num_threads(saved);
    CHECK(gw1 == gw2);
  }
  const Conv3dShape s{4, 64, 64, 8, 8, 8, 3, 1, 1};  // 256 tiles
  REQUIRE(conv3d_detail::winograd_wgrad_preferred(s));
  const Operands o = operands(s, rng, false);
  auto gw = o.gw0, gw_wino = o.gw0;
  std::vector<float> gb(s.Cout, 0.5f), gb_fp32 = gb, gw_fp32 = o.gw0;
  conv3d_bwd_weights(s, o.x.data(), o.gy.data(), gw.data(), gb.data(), Precision::bf16);
  conv3d_bwd_weights(s, o.x.data(), o.gy.data(), gw_fp32.data(), gb_fp32.data(), Precision::fp32);
  REQUIRE(winograd_wgrad_bf16(s, o.x.data(), o.gy.data(), gw_wino.data()));
  CHECK(gw == gw_wino);  // the bf16 Winograd kernel ran
  CHECK(gb == gb_fp32);  // the bias gradient: the fp32 sum
}

TEST_CASE("kernels winograd wgrad bf16: the bf16 rule takes 64 tiles at any channel count, and dispatch follows it",
          "[kernels][bf16][winograd]") {
  const Conv3dShape s{1, 128, 128, 8, 8, 8, 3, 1, 1};  // 64 tiles, 128 x 128 channels: fp32 keeps the direct kernel
  CHECK(conv3d_detail::winograd_wgrad_bf16_preferred(s));
  CHECK_FALSE(conv3d_detail::winograd_wgrad_preferred(s));
  CHECK_FALSE(conv3d_detail::winograd_wgrad_bf16_preferred(Conv3dShape{4, 64, 64, 4, 4, 4, 3, 1, 1}));  // 32 tiles
  CHECK_FALSE(conv3d_detail::winograd_wgrad_bf16_preferred(Conv3dShape{1, 512, 512, 8, 8, 8, 3, 1, 1}));
  if (!bf16_here()) return;
  Rng rng(105);
  const Operands o = operands(s, rng, false);
  auto gw = o.gw0, gw_wino = o.gw0;
  conv3d_bwd_weights(s, o.x.data(), o.gy.data(), gw.data(), nullptr, Precision::bf16);
  REQUIRE(winograd_wgrad_bf16(s, o.x.data(), o.gy.data(), gw_wino.data()));
  CHECK(gw == gw_wino);  // the bf16 Winograd kernel ran
}
