// Winograd F(2x2x2, 3x3x3) forward and backward-data (both ISAs, forced through winograd_fwd /
// winograd_bwd_data) against the double reference over an edge sweep: extents odd and even down to 1
// (the tiles' tails), channels off the vector (zero-padded transform columns), N 1 .. 3, bias or
// none, += into a non-zero gx and the overwrite; the same bits on 1 and 2 threads and from the
// upsampled packing as from upsampling first; and the values of a scalar model that makes the same
// sums in the same order (winograd_model), so moving work in the kernel cannot change a bit unnoticed.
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
#include "tensor/kernels/bf16.h"
#include "tensor/kernels/conv3d.h"
#include "tensor/kernels/winograd.h"
#include "tensor/kernels/winograd_transform.h"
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

// The fp32 kernel's sums in its order, scalar, one output at a time: dst (N, Co, D, H, W) (+)= the k3 s1 p1
// conv of src (N, Ci, D, H, W) with channels padded to CinP = a multiple of VB (zeros, as the packed grid).
// U = G g G^T (weights_3d; transposed: w[i][o] flipped, backward-data), V = B^T d B (input_1d along
// i, then j, then k), M = the sum over c = 0 .. CinP - 1 of V U by fma from 0 (the GEMM's register
// tile), y = A^T M A (output_1d along k, then j, then i) + bias. The kernels' transforms, loops and
// stores may move but not change these sums: the kernel must give the same values.
std::vector<float> winograd_model(const Conv3dShape& s, const float* src, const float* w, const float* bias,
                                  bool transposed, int VB, const float* dst0) {
  using namespace winograd_detail;
  const int Ci = transposed ? s.Cout : s.Cin, Co = transposed ? s.Cin : s.Cout, CinP = (Ci + VB - 1) / VB * VB;
  const int64_t vol = int64_t(s.D) * s.H * s.W;
  std::vector<float> u(size_t(Co) * CinP * 64, 0.f);  // [o][i][pos]
  for (int o = 0; o < Co; ++o)
    for (int i = 0; i < Ci; ++i) {
      float g[27];
      for (int q = 0; q < 27; ++q)
        g[q] = transposed ? w[(int64_t(i) * s.Cin + o) * 27 + 26 - q] : w[(int64_t(o) * s.Cin + i) * 27 + q];
      weights_3d(g, u.data() + (size_t(o) * CinP + i) * 64);
    }
  std::vector<float> dst(dst0, dst0 + size_t(s.N) * Co * vol), v(size_t(CinP) * 64);
  for (int n = 0; n < s.N; ++n)
    for (int z0 = 0; z0 < s.D; z0 += 2)
      for (int y0 = 0; y0 < s.H; y0 += 2)
        for (int x0 = 0; x0 < s.W; x0 += 2) {
          std::fill(v.begin(), v.end(), 0.f);
          for (int c = 0; c < Ci; ++c) {
            float* a = v.data() + size_t(c) * 64;
            for (int i = 0; i < 4; ++i)
              for (int j = 0; j < 4; ++j)
                for (int k = 0; k < 4; ++k) {
                  const int z = z0 - 1 + i, y = y0 - 1 + j, x = x0 - 1 + k;
                  const bool in = z >= 0 && z < s.D && y >= 0 && y < s.H && x >= 0 && x < s.W;
                  a[16 * i + 4 * j + k] = in ? src[((int64_t(n) * Ci + c) * s.D + z) * s.H * s.W + int64_t(y) * s.W + x] : 0.f;
                }
            for (int jk = 0; jk < 16; ++jk) input_1d(a + jk, 16);
            for (int i = 0; i < 4; ++i)
              for (int k = 0; k < 4; ++k) input_1d(a + 16 * i + k, 4);
            for (int ij = 0; ij < 16; ++ij) input_1d(a + 4 * ij, 1);
          }
          for (int o = 0; o < Co; ++o) {
            float m[64], t1[32], t2[16], out[8];
            for (int pos = 0; pos < 64; ++pos) {
              m[pos] = 0.f;
              for (int c = 0; c < CinP; ++c) m[pos] = std::fma(v[size_t(c) * 64 + pos], u[(size_t(o) * CinP + c) * 64 + pos], m[pos]);
            }
            for (int ij = 0; ij < 16; ++ij) output_1d(m + 4 * ij, 1, t1 + 2 * ij, 1);
            for (int i = 0; i < 4; ++i)
              for (int k = 0; k < 2; ++k) output_1d(t1 + 8 * i + k, 2, t2 + 4 * i + k, 2);
            for (int jk = 0; jk < 4; ++jk) output_1d(t2 + jk, 4, out + jk, 4);
            for (int q = 0; q < 8; ++q) {
              const int z = z0 + q / 4, y = y0 + q / 2 % 2, x = x0 + q % 2;
              if (z >= s.D || y >= s.H || x >= s.W) continue;
              float& d = dst[((int64_t(n) * Co + o) * s.D + z) * s.H * s.W + int64_t(y) * s.W + x];
              const float val = out[q] + (bias ? bias[o] : 0.f);
              d = transposed ? d + val : val;
            }
          }
        }
  return dst;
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
  // the forward and backward-data with few outputs take it (winograd_takes, the rule at 16 channels, does not)
  CHECK(winograd_fwd_takes(Conv3dShape{8, 32, 8, 8, 8, 8, 3, 1, 1}));
  CHECK(winograd_bwd_data_takes(Conv3dShape{8, 32, 8, 8, 8, 8, 3, 1, 1}));
  CHECK_FALSE(winograd_takes(Conv3dShape{8, 32, 8, 8, 8, 8, 3, 1, 1}));
  CHECK_FALSE(winograd_fwd_takes(Conv3dShape{8, 16, 8, 8, 8, 8, 3, 1, 1}));
  CHECK_FALSE(winograd_bwd_data_takes(Conv3dShape{8, 16, 8, 8, 8, 8, 3, 1, 1}));
  // up = 2 needs even extents
  CHECK_FALSE(winograd_fwd(best_isa(), Conv3dShape{1, 4, 4, 5, 4, 4, 3, 1, 1}, buf.data(), buf.data(), nullptr,
                           out.data(), 2));
  CHECK(out == std::vector<float>(4096, 2.f));
}

TEST_CASE("kernels winograd: same bits on 1, 2 and 3 threads, and upsampled while packed as upsampled first",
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
      // 3 threads on this machine's 2 cores: blocks taken from a preempted thread's share (share_queue.h), whose
      // planes the taker's ring packs again, out of order (winograd_simd.h)
      const auto one = winograd_outputs_on(1, ny, nx, fwd, bwd);
      CHECK(one == winograd_outputs_on(2, ny, nx, fwd, bwd));
      CHECK(one == winograd_outputs_on(3, ny, nx, fwd, bwd));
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

TEST_CASE("kernels winograd: the values of the scalar model's sums in the kernel's order", "[kernels][winograd]") {
  Rng rng(35);
  for (const Conv3dShape& s : {Conv3dShape{2, 19, 24, 3, 3, 35, 3, 1, 1}, Conv3dShape{1, 17, 20, 5, 4, 3, 3, 1, 1},
                               Conv3dShape{2, 33, 18, 6, 6, 6, 3, 1, 1}, Conv3dShape{1, 24, 17, 2, 5, 17, 3, 1, 1},
                               Conv3dShape{2, 140, 240, 3, 4, 5, 3, 1, 1},  // U past kBigU: one block per thread
                               Conv3dShape{2, 16, 12, 4, 3, 5, 3, 1, 1}, Conv3dShape{1, 50, 64, 3, 4, 3, 3, 1, 1},  // KP 16, 64
                               Conv3dShape{1, 48, 16, 4, 5, 3, 3, 1, 1}}) {                                              // KP 48
    INFO(shape_name(s));
    const size_t nx = size_t(s.N) * s.Cin * s.D * s.H * s.W, ny = size_t(s.N) * s.Cout * s.D * s.H * s.W;
    const auto x = random_vec<float>(nx, rng), w = random_vec<float>(size_t(s.Cout) * s.Cin * 27, rng);
    const auto b = random_vec<float>(s.Cout, rng), gy = random_vec<float>(ny, rng), gx0 = random_vec<float>(nx, rng);
    for (Isa isa : isas_here()) {
      INFO(isa_name(isa));
      const int VB = isa == Isa::avx512 ? 16 : 8;
      std::vector<float> y(ny, NAN), gx = gx0;
      REQUIRE(winograd_fwd(isa, s, x.data(), w.data(), b.data(), y.data()));
      CHECK(y == winograd_model(s, x.data(), w.data(), b.data(), false, VB, std::vector<float>(ny, NAN).data()));
      REQUIRE(winograd_bwd_data(isa, s, gy.data(), w.data(), gx.data()));
      CHECK(gx == winograd_model(s, gy.data(), w.data(), nullptr, true, VB, gx0.data()));
    }
  }
}

TEST_CASE("kernels winograd: outputs of 8 MiB and more, stored non-temporally, equal the scalar model",
          "[kernels][winograd]") {
  Rng rng(37);
  // 64-byte rows (streamed), and rows of 66 floats (streamed where a run's row is a whole line)
  for (const Conv3dShape& s : {Conv3dShape{4, 16, 16, 32, 32, 32, 3, 1, 1}, Conv3dShape{1, 16, 16, 33, 64, 66, 3, 1, 1}}) {
    INFO(shape_name(s));
    const size_t nx = size_t(s.N) * s.Cin * s.D * s.H * s.W, ny = size_t(s.N) * s.Cout * s.D * s.H * s.W;
    REQUIRE(ny * 4 >= (size_t(8) << 20));
    const auto x = random_vec<float>(nx, rng), w = random_vec<float>(size_t(s.Cout) * s.Cin * 27, rng);
    const auto b = random_vec<float>(s.Cout, rng), gy = random_vec<float>(ny, rng);
    for (Isa isa : isas_here()) {
      INFO(isa_name(isa));
      const int VB = isa == Isa::avx512 ? 16 : 8;
      std::vector<float> y(ny, NAN), gx(nx, NAN);
      REQUIRE(winograd_fwd(isa, s, x.data(), w.data(), b.data(), y.data()));
      CHECK(y == winograd_model(s, x.data(), w.data(), b.data(), false, VB, std::vector<float>(ny, NAN).data()));
      REQUIRE(winograd_bwd_data(isa, s, gy.data(), w.data(), gx.data(), true));  // overwrite: streamed too
      CHECK(gx == winograd_model(s, gy.data(), w.data(), nullptr, true, VB, std::vector<float>(nx, 0.f).data()));
    }
  }
}

TEST_CASE("kernels winograd: with a residual, y = res + the forward, bit for bit (streamed and tail rows too)",
          "[kernels][winograd]") {
  Rng rng(38);
  // odd extents (masked tails), a Cout tail, and an output of 8 MiB (non-temporal stores)
  for (const Conv3dShape& s : {Conv3dShape{2, 16, 20, 5, 7, 9, 3, 1, 1}, Conv3dShape{4, 16, 16, 32, 32, 32, 3, 1, 1}}) {
    INFO(shape_name(s));
    const size_t nx = size_t(s.N) * s.Cin * s.D * s.H * s.W, ny = size_t(s.N) * s.Cout * s.D * s.H * s.W;
    const auto x = random_vec<float>(nx, rng), w = random_vec<float>(size_t(s.Cout) * s.Cin * 27, rng);
    const auto b = random_vec<float>(s.Cout, rng), res = random_vec<float>(ny, rng);
    for (Isa isa : isas_here()) {
      INFO(isa_name(isa));
      std::vector<float> y(ny, NAN), y_res(ny, NAN);
      REQUIRE(winograd_fwd(isa, s, x.data(), w.data(), b.data(), y.data()));
      REQUIRE(winograd_fwd(isa, s, x.data(), w.data(), b.data(), y_res.data(), 1, res.data()));
      for (size_t i = 0; i < ny; ++i) y[i] = res[i] + y[i];
      CHECK(y == y_res);
    }
    if (has_avx512_bf16()) {
      std::vector<float> y(ny, NAN), y_res(ny, NAN);
      REQUIRE(winograd_fwd_bf16(s, x.data(), w.data(), b.data(), y.data()));
      REQUIRE(winograd_fwd_bf16(s, x.data(), w.data(), b.data(), y_res.data(), 1, res.data()));
      for (size_t i = 0; i < ny; ++i) y[i] = res[i] + y[i];
      CHECK(y == y_res);
    }
  }
}
