// bf16: the fp32 -> bf16 rounding (hand-computed cases, the AVX2 loop against the scalar one) and
// the bf16 conv3d kernels (AVX512-BF16) against the reference over the fp32 sweep's edges. Each
// kernel output is checked twice:
//   exact:    against the double reference on the bf16-rounded operands: only fp32 accumulation error
//             may remain (this pins the pair layouts, taps and tails);
//   accuracy: against the double reference on the fp32 operands, within sum |a| |b| x 2 u per
//             element (check_bf16_bound, bf16_test_util.h).
// Skipped, with a warning, where the CPU has no AVX512-BF16.
#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <iterator>
#include <string>
#include <utility>
#include <vector>

#include "tensor/cpu.h"
#include "tensor/kernels/bf16.h"
#include "tensor/kernels/conv3d.h"
#include "tensor/kernels/conv3d_pack.h"
#include "bf16_test_util.h"
#include "conv3d_test_util.h"
#include "test_kernels_util.h"

using namespace genudc;
using namespace genudc::testing;

namespace {

float from_bits(uint32_t u) {
  float f;
  std::memcpy(&f, &u, sizeof f);
  return f;
}

struct Operands {
  std::vector<float> x, w, b, gy;
};

void check_conv3d_bf16(const Conv3dShape& s, Rng& rng) {
  INFO("n" << s.N << " ic" << s.Cin << " oc" << s.Cout << " d" << s.D << "h" << s.H << "w" << s.W << " k" << s.K << "s"
            << s.stride << "p" << s.pad);
  const size_t nx = size_t(s.N) * s.Cin * s.D * s.H * s.W, nw = size_t(s.Cout) * s.Cin * s.K * s.K * s.K;
  const size_t ny = size_t(s.N) * s.Cout * s.OD() * s.OH() * s.OW();
  const Operands o{random_vec<float>(nx, rng), random_vec<float>(nw, rng), random_vec<float>(s.Cout, rng),
                   random_vec<float>(ny, rng)};
  const std::vector<double> xr = rounded(o.x), wr = rounded(o.w), gyr = rounded(o.gy), bd = as_double(o.b);
  const std::vector<double> xd = as_double(o.x), wd = as_double(o.w), gyd = as_double(o.gy);
  const std::vector<double> xa = magnitudes(o.x), wa = magnitudes(o.w), gya = magnitudes(o.gy);

  // forward (overwrites: NaN before)
  std::vector<float> y(ny, NAN);
  REQUIRE(conv3d_fwd_bf16(s, o.x.data(), o.w.data(), o.b.data(), y.data()));
  std::vector<double> y_exact(ny), y_ref(ny), y_abs(ny);
  conv3d_fwd_ref<double>(s, xr.data(), wr.data(), bd.data(), y_exact.data());
  conv3d_fwd_ref<double>(s, xd.data(), wd.data(), bd.data(), y_ref.data());
  conv3d_fwd_ref<double>(s, xa.data(), wa.data(), nullptr, y_abs.data());
  GENUDC_CHECK_CLOSE(y, y_exact, 2e-5 * std::sqrt(double(s.Cin * s.K * s.K * s.K)), 1e-5);
  check_bf16_bound(y, y_ref, y_abs, std::vector<float>(ny, 0.f));

  // backward-data (accumulates into random values)
  const auto gx0 = random_vec<float>(nx, rng);
  auto gx = gx0;
  REQUIRE(conv3d_bwd_data_bf16(s, o.gy.data(), o.w.data(), gx.data()));
  std::vector<double> gx_exact = as_double(gx0), gx_ref = as_double(gx0), gx_abs(nx, 0.0);
  conv3d_bwd_data_ref<double>(s, gyr.data(), wr.data(), gx_exact.data());
  conv3d_bwd_data_ref<double>(s, gyd.data(), wd.data(), gx_ref.data());
  conv3d_bwd_data_ref<double>(s, gya.data(), wa.data(), gx_abs.data());
  GENUDC_CHECK_CLOSE(gx, gx_exact, 2e-5 * std::sqrt(double(s.Cout * s.K * s.K * s.K)), 1e-5);
  check_bf16_bound(gx, gx_ref, gx_abs, gx0);

  // backward-weights and bias (accumulate); the bias gradient is an fp32 sum of gy
  const auto gw0 = random_vec<float>(nw, rng), gb0 = random_vec<float>(s.Cout, rng);
  auto gw = gw0, gb = gb0;
  REQUIRE(conv3d_bwd_weights_bf16(s, o.x.data(), o.gy.data(), gw.data(), gb.data()));
  std::vector<double> gw_exact = as_double(gw0), gw_ref = as_double(gw0), gw_abs(nw, 0.0), gb_ref = as_double(gb0);
  std::vector<double> unused(nw, 0.0);
  conv3d_bwd_weights_ref<double>(s, xr.data(), gyr.data(), gw_exact.data(), nullptr);
  conv3d_bwd_weights_ref<double>(s, xd.data(), gyd.data(), gw_ref.data(), gb_ref.data());
  conv3d_bwd_weights_ref<double>(s, xa.data(), gya.data(), gw_abs.data(), nullptr);
  const double tol_w = 2e-5 * std::sqrt(double(ny / s.Cout));
  GENUDC_CHECK_CLOSE(gw, gw_exact, tol_w, 1e-5);
  check_bf16_bound(gw, gw_ref, gw_abs, gw0);
  GENUDC_CHECK_CLOSE(gb, gb_ref, tol_w, 1e-5);
}

}  // namespace

TEST_CASE("bf16 rounding: nearest, ties to even, NaN, infinities, denormals", "[kernels][bf16]") {
  CHECK(bf16_from_float(1.0f) == 0x3F80);
  CHECK(bf16_from_float(from_bits(0x3F808000)) == 0x3F80);  // 1 + 2^-8: a tie, down to even
  CHECK(bf16_from_float(from_bits(0x3F818000)) == 0x3F82);  // 1 + 3 * 2^-8: a tie, up to even
  CHECK(bf16_from_float(from_bits(0x3F808001)) == 0x3F81);  // just above the tie
  CHECK(bf16_from_float(from_bits(0x3F807FFF)) == 0x3F80);  // just below it
  CHECK(bf16_from_float(-0.0f) == 0x8000);
  CHECK(bf16_from_float(INFINITY) == 0x7F80);
  CHECK(bf16_from_float(-INFINITY) == 0xFF80);
  CHECK(bf16_from_float(from_bits(0x7F7FFFFF)) == 0x7F80);  // FLT_MAX rounds to infinity
  CHECK(bf16_from_float(from_bits(0x7F800001)) == 0x7FC0);  // a signalling NaN stays NaN (not inf)
  CHECK(bf16_from_float(from_bits(0xFFC00000)) == 0xFFC0);
  CHECK(bf16_from_float(from_bits(0x00018000)) == 0x0002);  // a denormal tie, up to even (no flush)
  CHECK(bf16_from_float(from_bits(0x00008000)) == 0x0000);
  CHECK(float_from_bf16(0x4049) == 3.140625f);
  CHECK(bf16_pair(1.0f, -2.0f) == 0xC0003F80u);
}

TEST_CASE("bf16 rounding: the AVX2 loops equal the scalar ones on any bits", "[kernels][bf16]") {
  Rng rng(7);
  std::vector<float> v(1003);  // not a multiple of 8: the scalar tail too
  for (auto& f : v) f = from_bits(uint32_t(rng.uniform_double() * 4294967295.0));
  const uint32_t specials[] = {0x7F800000, 0xFF800000, 0x7F800001, 0x7FFFFFFF, 0x00000001, 0x80008000, 0x7F7FFFFF, 0};
  for (size_t i = 0; i < std::size(specials); ++i) v[100 * i] = from_bits(specials[i]);
  std::vector<uint16_t> fast(v.size());
  bf16_from_float(v.data(), int64_t(v.size()), fast.data());
  std::vector<uint32_t> pairs(v.size() - 1), lone(v.size());
  bf16_pairs(v.data(), v.data() + 1, int64_t(pairs.size()), pairs.data());
  bf16_pairs(v.data(), nullptr, int64_t(lone.size()), lone.data());
  size_t mismatches = 0;
  for (size_t i = 0; i < v.size(); ++i) {
    mismatches += fast[i] != bf16_from_float(v[i]) || lone[i] != bf16_from_float(v[i]);
    if (i + 1 < v.size()) mismatches += pairs[i] != bf16_pair(v[i], v[i + 1]);
  }
  CHECK(mismatches == 0);
  for (float f : random_vec<float>(1000, rng, -1e6, 1e6))  // rounding, not truncation: <= u = 2^-8 relative
    CHECK(std::abs(bf16_round(f) - f) <= std::ldexp(std::abs(f), -8));
}

// pack_grid_pairs_x (its AVX-512 pairing): its items are bf16_pair of pack_grid's fp32 grid, on any bits
// (NaN, infinities, denormals, ties), for the x of stride 1 and 2 (step 1, partner = stride) and gy (step 2,
// partner 1, an odd row's last half zero); channel tails, a block of 3 channels (the 8-wide pairing), row
// runs that are not a multiple of 16 (masked stores).
TEST_CASE("bf16 rounding: the paired packs are bf16_pair of the fp32 pack on any bits", "[kernels][bf16]") {
  if (!bf16_here()) return;  // pack_grid_pairs_x pairs with AVX-512
  Rng rng(8);
  struct Case {
    int C, D, H, W, CBW, step, partner, lo, hi_y;  // margins: lo per side, hi = (lo, hi_y, lo)
  };
  const Case cases[] = {{19, 3, 4, 13, 16, 1, 1, 1, 1}, {16, 2, 3, 17, 16, 1, 2, 1, 0}, {3, 2, 5, 21, 3, 1, 2, 1, 1},
                        {32, 2, 2, 11, 16, 2, 1, 0, 0}, {17, 1, 3, 6, 16, 2, 1, 0, 0}};
  for (const Case& c : cases) {
    conv3d_detail::GridMargins m(c.lo);
    m.hi[1] = c.hi_y;
    INFO("C " << c.C << " W " << c.W << " CBW " << c.CBW << " step " << c.step << " partner " << c.partner);
    const int N = 2;
    std::vector<float> x(size_t(N) * c.C * c.D * c.H * c.W);
    for (auto& f : x) f = from_bits(uint32_t(rng.uniform_double() * 4294967295.0));
    const uint32_t specials[] = {0x7F800000, 0xFF800000, 0x7F800001, 0x7FFFFFFF, 0x00000001, 0x80008000, 0x3F808000};
    for (size_t i = 0; i < std::size(specials); ++i) x[37 * i] = from_bits(specials[i]);
    conv3d_detail::Workspace fp_ws(0), pair_ws(0);
    const auto g = conv3d_detail::pack_grid(x.data(), N, c.C, c.D, c.H, c.W, c.CBW, m, fp_ws);
    const int out_X = c.step == 1 ? g.X : (g.X + 1) / 2;
    const auto p = conv3d_detail::pack_grid_pairs_x(x.data(), N, c.C, c.D, c.H, c.W, c.CBW, m, c.step, c.partner,
                                                    out_X, pair_ws);
    REQUIRE((p.Z == g.Z && p.Y == g.Y && p.X == out_X && p.NB == g.NB));
    size_t mismatches = 0;
    for (int64_t row = 0; row < int64_t(N) * g.NB * g.Z * g.Y; ++row)  // (n, nb, z, y): both grids' row order
      for (int mx = 0; mx < out_X; ++mx)
        for (int ch = 0; ch < c.CBW; ++ch) {
          const float* r = g.data + row * g.X * c.CBW;
          const int q = mx * c.step + c.partner;
          const uint32_t want = bf16_pair(r[mx * c.step * c.CBW + ch], q < g.X ? r[q * c.CBW + ch] : 0.f);
          mismatches += p.data[(row * out_X + mx) * c.CBW + ch] != want;
        }
    CHECK(mismatches == 0);
  }
}

// pack_weights_bf16 (its full 16 x 16 chunks paired in registers, pack_weight_pairs16_avx512, and the other
// chunks paired from the fp32 chunk): bf16_pair of the weights of input channels (2 c2, 2 c2 + 1), zero past
// the channels, on any bits, both layouts.
TEST_CASE("bf16 rounding: the paired weight packs are bf16_pair of the weights on any bits", "[kernels][bf16]") {
  if (!bf16_here()) return;
  Rng rng(9);
  for (auto [Cin, Cout] : {std::pair{32, 48}, {40, 16}, {16, 21}, {3, 32}})
    for (bool transposed : {false, true}) {
      INFO("Cin " << Cin << " Cout " << Cout << " transposed " << transposed);
      const Conv3dShape s{1, Cin, Cout, 4, 4, 4, 3, 1, 1};
      const int n_out = transposed ? Cin : Cout, n_in = transposed ? Cout : Cin;
      const int CBW = std::min(n_in + (n_in & 1), 16), half = CBW / 2, OB = (n_out + 15) / 16, SB = (n_in + CBW - 1) / CBW;
      std::vector<float> w(size_t(Cout) * Cin * 27);
      for (auto& f : w) f = from_bits(uint32_t(rng.uniform_double() * 4294967295.0));
      std::vector<conv3d_detail::Bf16Pair> wp(size_t(OB) * SB * 27 * half * 16);
      conv3d_detail::pack_weights_bf16(s, w.data(), transposed, 16, CBW, OB, SB, wp.data());
      const auto weight = [&](int out, int in, int k) {
        if (out >= n_out || in >= n_in) return 0.f;
        return w[(size_t(transposed ? in : out) * Cin + (transposed ? out : in)) * 27 + k];
      };
      size_t mismatches = 0;
      for (int ob = 0; ob < OB; ++ob)
        for (int sb = 0; sb < SB; ++sb)
          for (int k = 0; k < 27; ++k)
            for (int c2 = 0; c2 < half; ++c2)
              for (int o = 0; o < 16; ++o) {
                const int out = ob * 16 + o, in = sb * CBW + 2 * c2;
                const uint32_t want = bf16_pair(weight(out, in, k), weight(out, in + 1, k));
                mismatches += wp[(((size_t(ob) * SB + sb) * 27 + k) * half + c2) * 16 + o] != want;
              }
      CHECK(mismatches == 0);
    }
}

TEST_CASE("kernels conv3d bf16: channels below, at and above the block (k3 s1 p1, odd extents)", "[kernels][bf16]") {
  if (!bf16_here()) return;
  Rng rng(11);
  for (int c : {5, 8, 16, 19, 33}) check_conv3d_bf16(Conv3dShape{1, c, c + 3, 5, 6, 7, 3, 1, 1}, rng);
}

TEST_CASE("kernels conv3d bf16: stride 2 with padding, odd and even extents, k3 without padding", "[kernels][bf16]") {
  if (!bf16_here()) return;
  Rng rng(12);
  check_conv3d_bf16(Conv3dShape{2, 17, 18, 7, 6, 9, 3, 2, 1}, rng);
  check_conv3d_bf16(Conv3dShape{1, 8, 16, 8, 8, 8, 3, 2, 1}, rng);
  check_conv3d_bf16(Conv3dShape{1, 6, 9, 5, 7, 6, 3, 2, 0}, rng);
  check_conv3d_bf16(Conv3dShape{2, 9, 17, 6, 5, 7, 3, 1, 0}, rng);
  check_conv3d_bf16(Conv3dShape{1, 16, 33, 5, 6, 7, 1, 2, 0}, rng);  // k1 stride 2: the gather path too
  check_conv3d_bf16(Conv3dShape{1, 7, 5, 3, 3, 4, 1, 1, 1}, rng);
}

TEST_CASE("kernels conv3d bf16: the Cin = 3 input layer and long rows (W > tile)", "[kernels][bf16]") {
  if (!bf16_here()) return;
  Rng rng(13);
  check_conv3d_bf16(Conv3dShape{2, 3, 32, 6, 5, 9, 3, 1, 1}, rng);
  check_conv3d_bf16(Conv3dShape{1, 3, 20, 4, 3, 37, 3, 2, 1}, rng);
  check_conv3d_bf16(Conv3dShape{1, 18, 16, 3, 3, 41, 3, 1, 1}, rng);
}

TEST_CASE("kernels conv3d bf16: rows of at most 4 positions with 2 to 6 output blocks, tiles over several planes",
          "[kernels][bf16]") {
  if (!bf16_here()) return;
  Rng rng(15);
  check_conv3d_bf16(Conv3dShape{2, 20, 64, 3, 4, 4, 3, 1, 1}, rng);  // fwd short-row tile; wgrad rows of 2 items
  check_conv3d_bf16(Conv3dShape{1, 66, 70, 4, 3, 3, 3, 1, 1}, rng);  // 5 blocks (tail), odd channels
  check_conv3d_bf16(Conv3dShape{2, 96, 33, 2, 3, 1, 3, 1, 1}, rng);  // bwd-data: 6 blocks, rows of 1
  check_conv3d_bf16(Conv3dShape{1, 67, 20, 4, 4, 3, 3, 2, 1}, rng);  // stride 2: bwd-data classes of 2 and 1
}

TEST_CASE("kernels conv3d bf16: the pointwise shape is refused, untouched", "[kernels][bf16]") {
  if (!bf16_here()) return;
  const Conv3dShape s{1, 4, 4, 2, 2, 2, 1, 1, 0};
  std::vector<float> x(32, 1.f), w(16, 1.f), y(32, 7.f);
  CHECK_FALSE(conv3d_fwd_bf16(s, x.data(), w.data(), nullptr, y.data()));
  CHECK(y == std::vector<float>(32, 7.f));
}

TEST_CASE("kernels conv3d bf16: dispatched by Precision, same bits on 1 and 2 threads", "[kernels][bf16]") {
  if (!bf16_here()) return;
  Rng rng(14);
  // the short-row tile and backward-weights tiles across planes and batch items, on 1 and 2 threads
  for (const Conv3dShape& t : {Conv3dShape{4, 64, 72, 4, 4, 4, 3, 1, 1}, Conv3dShape{3, 40, 64, 5, 4, 7, 3, 2, 1}}) {
    const auto xt = random_vec<float>(size_t(t.N) * t.Cin * t.D * t.H * t.W, rng);
    const auto wt = random_vec<float>(size_t(t.Cout) * t.Cin * 27, rng);
    const auto gyt = random_vec<float>(size_t(t.N) * t.Cout * t.OD() * t.OH() * t.OW(), rng);
    CHECK(conv3d_all_outputs(t, xt, wt, gyt, 1, Precision::bf16) == conv3d_all_outputs(t, xt, wt, gyt, 2, Precision::bf16));
  }
  const Conv3dShape s{2, 24, 40, 6, 7, 8, 3, 1, 1};
  const size_t nx = size_t(s.N) * s.Cin * s.D * s.H * s.W, nw = size_t(s.Cout) * s.Cin * 27;
  const size_t ny = size_t(s.N) * s.Cout * s.OD() * s.OH() * s.OW();
  const auto x = random_vec<float>(nx, rng), w = random_vec<float>(nw, rng), gy = random_vec<float>(ny, rng);
  const std::vector<float> out = conv3d_all_outputs(s, x, w, gy, 1, Precision::bf16);
  CHECK(out == conv3d_all_outputs(s, x, w, gy, 2, Precision::bf16));
  std::vector<float> y_bf16(ny), y_fp32(ny);
  REQUIRE(conv3d_fwd_bf16(s, x.data(), w.data(), nullptr, y_bf16.data()));
  conv3d_fwd(s, x.data(), w.data(), nullptr, y_fp32.data());
  CHECK(std::vector<float>(out.begin(), out.begin() + ny) == y_bf16);  // the bf16 kernel ran
  CHECK(y_bf16 != y_fp32);
}

// The layers with few output channels keep fp32 kernels under Precision::bf16 where those were faster
// (conv3d_fast.cpp): the forward at Cout <= 8 on rows of at most 8 (over 8: the bf16 direct kernel at Cout <= 4),
// the backward-data from Cout <= 4 into Cin <= 16, the backward-weights below 16 outputs with more
// inputs (the small-output and swapped kernels); the other passes stay bf16.
TEST_CASE("kernels conv3d bf16: few output channels keep the fp32 forward / backward-weights", "[kernels][bf16]") {
  if (!bf16_here()) return;
  Rng rng(16);
  struct Case {
    Conv3dShape s;
    bool fwd_fp32, bwd_data_fp32;
  };
  for (const Case& c : {Case{{2, 16, 3, 5, 4, 6, 3, 1, 1}, true, true}, Case{{2, 24, 3, 4, 5, 6, 3, 1, 1}, true, false},
                        Case{{2, 24, 8, 4, 5, 6, 3, 1, 1}, true, false},
                        Case{{2, 24, 8, 3, 4, 10, 3, 1, 1}, false, false}}) {
    const Conv3dShape& s = c.s;
    const size_t nx = size_t(s.N) * s.Cin * s.D * s.H * s.W, nw = size_t(s.Cout) * s.Cin * 27;
    const size_t ny = size_t(s.N) * s.Cout * s.OD() * s.OH() * s.OW();
    const auto x = random_vec<float>(nx, rng), w = random_vec<float>(nw, rng), gy = random_vec<float>(ny, rng);
    const std::vector<float> a = conv3d_all_outputs(s, x, w, gy, 1, Precision::bf16);
    const std::vector<float> b = conv3d_all_outputs(s, x, w, gy, 1, Precision::fp32);
    auto part = [](const std::vector<float>& v, size_t from, size_t n) {
      return std::vector<float>(v.begin() + long(from), v.begin() + long(from + n));
    };
    CHECK((part(a, 0, ny) == part(b, 0, ny)) == c.fwd_fp32);
    CHECK((part(a, ny, nx) == part(b, ny, nx)) == c.bwd_data_fp32);
    CHECK(part(a, ny + nx, nw) == part(b, ny + nx, nw));  // backward-weights: fp32
  }
}

// Session 18's fp32 passes under bf16 (conv3d_fast.cpp fwd_precision, pointwise_wgrad_in_bf16): the stride-2
// forward from at most 16 input channels (32 stay bf16), the 1x1 backward-weights on grids from 16^3 with at
// most 1536 channel pairs (2048 stay bf16). Each pass is compared bit for bit with the fp32 dispatch.
TEST_CASE("kernels conv3d bf16: fp32 stride-2 forwards from 16 channels, 1x1 backward-weights with few pairs", "[kernels][bf16]") {
  if (!bf16_here()) return;
  Rng rng(18);
  struct Case {
    Conv3dShape s;
    bool fwd_fp32, bwd_data_fp32, bwd_weights_fp32;
  };
  for (const Case& c : {Case{{2, 16, 16, 4, 5, 6, 3, 2, 1}, true, false, true},
                        Case{{2, 32, 16, 4, 5, 6, 3, 2, 1}, false, false, true},
                        Case{{1, 48, 32, 16, 16, 16, 1, 1, 0}, true, true, true},
                        Case{{1, 64, 32, 16, 16, 16, 1, 1, 0}, true, true, false}}) {
    const Conv3dShape& s = c.s;
    INFO(shape_name(s));
    const size_t nx = size_t(s.N) * s.Cin * s.D * s.H * s.W, nw = size_t(s.Cout) * s.Cin * s.K * s.K * s.K;
    const size_t ny = size_t(s.N) * s.Cout * s.OD() * s.OH() * s.OW();
    const auto x = random_vec<float>(nx, rng), w = random_vec<float>(nw, rng), gy = random_vec<float>(ny, rng);
    const std::vector<float> a = conv3d_all_outputs(s, x, w, gy, 2, Precision::bf16);
    const std::vector<float> b = conv3d_all_outputs(s, x, w, gy, 2, Precision::fp32);
    auto same = [&](size_t from, size_t n) {
      return std::equal(a.begin() + long(from), a.begin() + long(from + n), b.begin() + long(from));
    };
    CHECK(same(0, ny) == c.fwd_fp32);
    CHECK(same(ny, nx) == c.bwd_data_fp32);
    CHECK(same(ny + nx, nw) == c.bwd_weights_fp32);
  }
}

// The bf16 direct forward at Cout <= 4 on rows over 8 positions (conv3d_direct_avx512bf16.cpp, through
// conv3d_fwd): odd Cin (the last pair's hi zero), Cin = 4, every Cout, rows ending inside a vector and
// inside a 32-position tile, H past a 16-row band and not a multiple of the tile's rows, D past a
// 16-plane slab, N = 2; NaN-filled outputs; the same bits on 1 and 2 threads.
TEST_CASE("kernels conv3d bf16: the direct forward with few outputs (pairs of input channels)", "[kernels][bf16]") {
  if (!bf16_here()) return;
  Rng rng(17);
  for (const Conv3dShape& s : {Conv3dShape{2, 19, 3, 18, 19, 37, 3, 1, 1}, Conv3dShape{1, 4, 1, 3, 5, 9, 3, 1, 1},
                               Conv3dShape{1, 5, 2, 4, 6, 17, 3, 1, 1}, Conv3dShape{2, 32, 4, 3, 7, 64, 3, 1, 1},
                               Conv3dShape{1, 33, 3, 5, 17, 33, 3, 1, 1}}) {
    INFO(shape_name(s));
    const size_t nx = size_t(s.N) * s.Cin * s.D * s.H * s.W, nw = size_t(s.Cout) * s.Cin * 27;
    const size_t ny = size_t(s.N) * s.Cout * s.D * s.H * s.W;
    const auto x = random_vec<float>(nx, rng), w = random_vec<float>(nw, rng), b = random_vec<float>(s.Cout, rng);
    std::vector<float> y(ny, NAN);
    conv3d_fwd(s, x.data(), w.data(), b.data(), y.data(), Precision::bf16);
    std::vector<double> y_exact(ny), y_ref(ny), y_abs(ny);
    const std::vector<double> xr = rounded(x), wr = rounded(w), bd = as_double(b);
    conv3d_fwd_ref<double>(s, xr.data(), wr.data(), bd.data(), y_exact.data());
    conv3d_fwd_ref<double>(s, as_double(x).data(), as_double(w).data(), bd.data(), y_ref.data());
    conv3d_fwd_ref<double>(s, magnitudes(x).data(), magnitudes(w).data(), nullptr, y_abs.data());
    GENUDC_CHECK_CLOSE(y, y_exact, 2e-5 * std::sqrt(double(s.Cin * 27)), 1e-5);
    check_bf16_bound(y, y_ref, y_abs, std::vector<float>(ny, 0.f));
    const auto gy = random_vec<float>(ny, rng);
    const std::vector<float> one = conv3d_all_outputs(s, x, w, gy, 1, Precision::bf16);
    CHECK(one == conv3d_all_outputs(s, x, w, gy, 2, Precision::bf16));
    std::vector<float> y32(ny);
    conv3d_fwd(s, x.data(), w.data(), b.data(), y32.data(), Precision::fp32);
    CHECK(y32 != y);  // the bf16 kernel ran
  }
}

// The bf16 backward-weights with few outputs on rows over 8 positions (conv3d_small_out_avx512bf16.cpp,
// through conv3d_bwd_weights): every Cout, Cin past a 16-channel block (zero lanes), odd rows (the padded
// row's last position pair half past it), N = 2, pad 0 and 1; += onto random gw and gb; the same bits on
// 1 and 2 threads; not the fp32 kernel's bits.
TEST_CASE("kernels conv3d bf16: the backward-weights with few outputs (pairs of positions)", "[kernels][bf16]") {
  if (!bf16_here()) return;
  Rng rng(18);
  for (const Conv3dShape& s : {Conv3dShape{2, 19, 3, 4, 5, 17, 3, 1, 1}, Conv3dShape{1, 32, 1, 3, 4, 9, 3, 1, 1},
                               Conv3dShape{1, 16, 2, 5, 3, 12, 3, 1, 1}, Conv3dShape{2, 33, 4, 3, 6, 21, 3, 1, 0},
                               Conv3dShape{1, 32, 3, 6, 7, 64, 3, 1, 1}}) {
    INFO(shape_name(s));
    const size_t nx = size_t(s.N) * s.Cin * s.D * s.H * s.W, nw = size_t(s.Cout) * s.Cin * 27;
    const size_t ny = size_t(s.N) * s.Cout * s.OD() * s.OH() * s.OW();
    const auto x = random_vec<float>(nx, rng), w = random_vec<float>(nw, rng), gy = random_vec<float>(ny, rng);
    const auto gw0 = random_vec<float>(nw, rng), gb0 = random_vec<float>(s.Cout, rng);
    auto gw = gw0, gb = gb0;
    conv3d_bwd_weights(s, x.data(), gy.data(), gw.data(), gb.data(), Precision::bf16);
    std::vector<double> gw_exact = as_double(gw0), gw_ref = as_double(gw0), gw_abs(nw, 0.0), gb_ref = as_double(gb0);
    conv3d_bwd_weights_ref<double>(s, rounded(x).data(), rounded(gy).data(), gw_exact.data(), nullptr);
    conv3d_bwd_weights_ref<double>(s, as_double(x).data(), as_double(gy).data(), gw_ref.data(), gb_ref.data());
    conv3d_bwd_weights_ref<double>(s, magnitudes(x).data(), magnitudes(gy).data(), gw_abs.data(), nullptr);
    const double tol_w = 2e-5 * std::sqrt(double(ny / s.Cout));
    GENUDC_CHECK_CLOSE(gw, gw_exact, tol_w, 1e-5);
    check_bf16_bound(gw, gw_ref, gw_abs, gw0);
    GENUDC_CHECK_CLOSE(gb, gb_ref, tol_w, 1e-5);
    const std::vector<float> one = conv3d_all_outputs(s, x, w, gy, 1, Precision::bf16);
    CHECK(one == conv3d_all_outputs(s, x, w, gy, 2, Precision::bf16));
    auto gw32 = gw0;
    conv3d_bwd_weights(s, x.data(), gy.data(), gw32.data(), nullptr, Precision::fp32);
    CHECK(gw32 != gw);  // the bf16 kernel ran
  }
}
