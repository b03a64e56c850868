// The Winograd F(2x2x2, 3x3x3) backward-weights (tensor/kernels/winograd_wgrad.h) against the double
// reference over an edge sweep: extents 1, 2, 3, 5, 7, 9 (odd: a last tile half outside), channels
// not multiples of 16, N 1..3, += into non-zero gw; the dispatched entry point with and without gb;
// the same bits on 1 and 2 threads; on a 2x-upsampled x read from the half-size source (up = 2) the
// same bits as on the upsampled tensor. AVX-512 only (the kernel's ISA); elsewhere the cases skip.
#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>
#include <vector>

#include "tensor/cpu.h"
#include "tensor/kernels/conv3d.h"
#include "tensor/kernels/winograd_wgrad.h"
#include "tensor/ops/resample_ref.h"
#include "conv3d_test_util.h"
#include "test_kernels_util.h"

using namespace genudc;
using namespace genudc::testing;
using genudc::conv3d_detail::winograd_wgrad;

namespace {

// The error bound of a gw entry: the transforms add up to 8 x cells and 8 gy cells per factor and G^T
// folds 4^3 positions at weights up to 1 (sum of |weights| per axis 2), so each of the N * D * H * W
// summed products carries rounding of a few max|x| * max|gy| * eps; summed in fp32 the errors grow like
// the square root of their number. The worst error seen over these cases was 8.7 of that unit (the
// direct kernel's worst: 10.7, on the same 7020-term case), 3x the direct kernel's at most.
constexpr double kWinoSlack = 32.0;
double wgrad_tol(const Conv3dShape& s, const std::vector<float>& x, const std::vector<float>& gy) {
  return kWinoSlack * wgrad_error_unit(s, x, gy) * std::numeric_limits<float>::epsilon();
}

// winograd_wgrad adding into random gw against the double reference added into the same gw.
void check_winograd(const Conv3dShape& s, Rng& rng) {
  INFO(wgrad_case_name(s));
  const size_t nx = size_t(s.N) * s.Cin * s.D * s.H * s.W, ny = size_t(s.N) * s.Cout * s.D * s.H * s.W;
  const size_t nw = size_t(s.Cout) * s.Cin * 27;
  const auto x = random_vec<float>(nx, rng), gy = random_vec<float>(ny, rng, -2.0, 2.0);
  const auto gw0 = random_vec<float>(nw, rng);
  std::vector<double> xd(x.begin(), x.end()), gyd(gy.begin(), gy.end()), gwd(gw0.begin(), gw0.end()), gbd(s.Cout);
  conv3d_bwd_weights_ref<double>(s, xd.data(), gyd.data(), gwd.data(), gbd.data());
  auto gw = gw0;
  winograd_wgrad(s, x.data(), gy.data(), gw.data());
  GENUDC_CHECK_CLOSE(gw, to_float(gwd), wgrad_tol(s, x, gy), 0.0);
}

}  // namespace

TEST_CASE("kernels winograd wgrad: odd and even extents 1 .. 9, channel tails, batches", "[kernels][winograd]") {
  if (best_isa() != Isa::avx512) return;  // the kernel is AVX-512 only (never dispatched elsewhere)
  Rng rng(91);
  const int extents[] = {1, 2, 3, 5, 7, 9};
  for (int d : extents)
    for (int w : extents) check_winograd(Conv3dShape{1 + (d + w) % 3, 16, 19, d, (d + w) % 4 + 1, w, 3, 1, 1}, rng);
  for (int c : {16, 17, 31, 33, 48, 50})  // channel tails on both sides, 1 .. 4 blocks (48: 3 vectors)
    check_winograd(Conv3dShape{2, c, 81 - c, 5, 4, 6, 3, 1, 1}, rng);
}

TEST_CASE("kernels winograd wgrad: many tiles (blocks, chunks) and wide channels", "[kernels][winograd]") {
  if (best_isa() != Isa::avx512) return;
  Rng rng(92);
  check_winograd(Conv3dShape{3, 24, 40, 13, 10, 18, 3, 1, 1}, rng);  // 1323 tiles: 11 blocks (the last 43), 2 chunks
  check_winograd(Conv3dShape{1, 130, 96, 6, 5, 7, 3, 1, 1}, rng);    // 9 and 6 blocks of channels
}

TEST_CASE("kernels winograd wgrad: the dispatched backward-weights adds gw and gb, gb may be null",
          "[kernels][winograd]") {
  Rng rng(93);
  const Conv3dShape s{2, 32, 48, 8, 7, 9, 3, 1, 1};
  REQUIRE(conv3d_detail::winograd_wgrad_accepts(s));
  const size_t nx = size_t(s.N) * s.Cin * s.D * s.H * s.W, ny = size_t(s.N) * s.Cout * s.D * s.H * s.W;
  const auto x = random_vec<float>(nx, rng), gy = random_vec<float>(ny, rng);
  const auto gw0 = random_vec<float>(size_t(s.Cout) * s.Cin * 27, rng), gb0 = random_vec<float>(s.Cout, rng);
  std::vector<double> xd(x.begin(), x.end()), gyd(gy.begin(), gy.end()), gwd(gw0.begin(), gw0.end());
  std::vector<double> gbd(gb0.begin(), gb0.end());
  conv3d_bwd_weights_ref<double>(s, xd.data(), gyd.data(), gwd.data(), gbd.data());
  auto gw = gw0, gb = gb0, gw_nob = gw0;
  conv3d_bwd_weights(s, x.data(), gy.data(), gw.data(), gb.data());
  conv3d_bwd_weights(s, x.data(), gy.data(), gw_nob.data(), nullptr);
  const double tol = wgrad_tol(s, x, gy);
  GENUDC_CHECK_CLOSE(gw, to_float(gwd), tol, 0.0);
  GENUDC_CHECK_CLOSE(gb, to_float(gbd), tol, 0.0);
  CHECK(gw_nob == gw);
}

TEST_CASE("kernels winograd wgrad: the dispatch rule takes 64 tiles up to 128 x 64 channels", "[kernels][winograd]") {
  CHECK(conv3d_detail::winograd_wgrad_preferred(Conv3dShape{8, 64, 64, 4, 4, 4, 3, 1, 1}));  // 64 tiles
  CHECK(conv3d_detail::winograd_wgrad_preferred(Conv3dShape{8, 32, 64, 4, 4, 4, 3, 1, 1}));
  CHECK(conv3d_detail::winograd_wgrad_preferred(Conv3dShape{8, 128, 64, 4, 4, 4, 3, 1, 1}));
  CHECK_FALSE(conv3d_detail::winograd_wgrad_preferred(Conv3dShape{8, 128, 128, 4, 4, 4, 3, 1, 1}));
  CHECK_FALSE(conv3d_detail::winograd_wgrad_preferred(Conv3dShape{4, 64, 64, 4, 4, 4, 3, 1, 1}));  // 32 tiles
  CHECK_FALSE(conv3d_detail::winograd_wgrad_preferred(Conv3dShape{1, 128, 128, 8, 8, 8, 3, 1, 1}));  // 64, 4 MiB dW~
  CHECK(conv3d_detail::winograd_wgrad_preferred(Conv3dShape{2, 128, 128, 8, 8, 8, 3, 1, 1}));      // 128 tiles
}

TEST_CASE("kernels winograd wgrad: the dispatch rule takes up to 512 x 256 channel pairs", "[kernels][winograd]") {
  CHECK(conv3d_detail::winograd_wgrad_preferred(Conv3dShape{16, 512, 256, 4, 4, 4, 3, 1, 1}));  // 128 tiles
  CHECK(conv3d_detail::winograd_wgrad_preferred(Conv3dShape{16, 384, 256, 4, 4, 4, 3, 1, 1}));
  CHECK_FALSE(conv3d_detail::winograd_wgrad_preferred(Conv3dShape{16, 512, 512, 4, 4, 4, 3, 1, 1}));
  CHECK_FALSE(conv3d_detail::winograd_wgrad_preferred(Conv3dShape{8, 512, 256, 4, 4, 4, 3, 1, 1}));  // 64 tiles
}

TEST_CASE("kernels winograd wgrad: same bits on 1 and 2 threads", "[kernels][winograd]") {
  if (best_isa() != Isa::avx512) return;
  Rng rng(94);
  for (const Conv3dShape& s : {Conv3dShape{2, 32, 32, 9, 8, 10, 3, 1, 1}, Conv3dShape{3, 24, 40, 13, 10, 18, 3, 1, 1},
                               Conv3dShape{8, 32, 64, 4, 4, 4, 3, 1, 1}}) {
    INFO(wgrad_case_name(s));
    const size_t nx = size_t(s.N) * s.Cin * s.D * s.H * s.W, ny = size_t(s.N) * s.Cout * s.D * s.H * s.W;
    const auto x = random_vec<float>(nx, rng), gy = random_vec<float>(ny, rng);
    std::vector<float> gw1(size_t(s.Cout) * s.Cin * 27, 0.f), gw2 = gw1;
    const int saved = num_threads();
    set_num_threads(1);
    winograd_wgrad(s, x.data(), gy.data(), gw1.data());
    set_num_threads(2);
    winograd_wgrad(s, x.data(), gy.data(), gw2.data());
    set_num_threads(saved);
    CHECK(gw1 == gw2);
  }
}

TEST_CASE("kernels winograd wgrad: up = 2 reads the half-size x, the same bits as the upsampled x",
          "[kernels][winograd]") {
  if (best_isa() != Isa::avx512) return;
  Rng rng(95);
  // channel tails, W = 2 and a long row (groups of 16 tiles across rows, and within one), many blocks
  for (const Conv3dShape& s : {Conv3dShape{2, 17, 20, 6, 4, 10, 3, 1, 1}, Conv3dShape{1, 16, 33, 4, 2, 2, 3, 1, 1},
                               Conv3dShape{1, 16, 16, 2, 4, 38, 3, 1, 1}, Conv3dShape{3, 24, 40, 12, 10, 18, 3, 1, 1}}) {
    INFO(wgrad_case_name(s));
    const size_t nlow = size_t(s.N) * s.Cin * (s.D / 2) * (s.H / 2) * (s.W / 2);
    const size_t ny = size_t(s.N) * s.Cout * s.D * s.H * s.W;
    const auto x = random_vec<float>(nlow, rng), gy = random_vec<float>(ny, rng);
    std::vector<float> up(nlow * 8);
    upsample2x_fwd_ref<float>(int64_t(s.N) * s.Cin, s.D / 2, s.H / 2, s.W / 2, x.data(), up.data());
    const auto gw0 = random_vec<float>(size_t(s.Cout) * s.Cin * 27, rng);
    auto gw_up = gw0, gw = gw0;
    winograd_wgrad(s, up.data(), gy.data(), gw_up.data());
    winograd_wgrad(s, x.data(), gy.data(), gw.data(), 2);
    CHECK(gw == gw_up);
  }
}
