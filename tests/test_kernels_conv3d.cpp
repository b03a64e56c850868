// conv3d SIMD kernels (both ISAs) against the reference over an edge sweep: channels below, at and
// above the block, Cin = 3, odd extents, stride 2 with padding, k1 and k3, N > 1, and every
// benchmarked shape (bench/op_shapes.h). Forward outputs
// are pre-filled with NaN (every element must be written); backward buffers hold random values
// (the kernels must add to them).
#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <string>
#include <utility>
#include <vector>

#include "bench/op_shapes.h"
#include "tensor/cpu.h"
#include "tensor/kernels/bf16.h"
#include "tensor/kernels/conv3d.h"
#include "tensor/kernels/conv3d_pack.h"
#include "tensor/kernels/conv3d_pointwise.h"
#include "tensor/kernels/winograd_wgrad.h"
#include "tensor/ops/resample_ref.h"
#include "conv3d_test_util.h"
#include "test_kernels_util.h"

using namespace genudc;
using namespace genudc::testing;

namespace {

// The SIMD kernels of every ISA in `isas` against the reference (computed once) on random data.
void check_conv3d(const std::vector<Isa>& isas, const Conv3dShape& s, Rng& rng) {
  INFO(shape_name(s));
  const size_t nx = size_t(s.N) * s.Cin * s.D * s.H * s.W, nw = size_t(s.Cout) * s.Cin * s.K * s.K * s.K;
  const size_t ny = size_t(s.N) * s.Cout * s.OD() * s.OH() * s.OW();
  const auto x = random_vec<float>(nx, rng), w = random_vec<float>(nw, rng), b = random_vec<float>(s.Cout, rng);
  const auto gy = random_vec<float>(ny, rng);
  const double tol = 2e-5 * std::sqrt(double(s.Cin * s.K * s.K * s.K));
  const auto gx0 = random_vec<float>(nx, rng), gw0 = random_vec<float>(nw, rng), gb0 = random_vec<float>(s.Cout, rng);
  std::vector<float> y_ref(ny);
  auto gx_ref = gx0, gw_ref = gw0, gb_ref = gb0;
  conv3d_fwd_ref<float>(s, x.data(), w.data(), b.data(), y_ref.data());
  conv3d_bwd_data_ref<float>(s, gy.data(), w.data(), gx_ref.data());
  conv3d_bwd_weights_ref<float>(s, x.data(), gy.data(), gw_ref.data(), gb_ref.data());
  for (Isa isa : isas) {
    INFO(isa_name(isa));
    std::vector<float> y(ny, NAN);
    REQUIRE(conv3d_fwd_simd(isa, s, x.data(), w.data(), b.data(), y.data()));
    GENUDC_CHECK_CLOSE(y, y_ref, tol, 1e-5);
    auto gx = gx0;
    REQUIRE(conv3d_bwd_data_simd(isa, s, gy.data(), w.data(), gx.data()));
    GENUDC_CHECK_CLOSE(gx, gx_ref, 2e-5 * std::sqrt(double(s.Cout * s.K * s.K * s.K)), 1e-5);
    auto gw = gw0, gb = gb0;
    REQUIRE(conv3d_bwd_weights_simd(isa, s, x.data(), gy.data(), gw.data(), gb.data()));
    const double tol_w = 2e-5 * std::sqrt(double(ny / s.Cout));
    GENUDC_CHECK_CLOSE(gw, gw_ref, tol_w, 1e-5);
    GENUDC_CHECK_CLOSE(gb, gb_ref, tol_w, 1e-5);
  }
}

}  // namespace

TEST_CASE("kernels conv3d: channels below, at and above the block (k3 s1 p1, odd extents)", "[kernels][conv3d]") {
  Rng rng(1);
  for (int c : {5, 8, 16, 19, 33}) check_conv3d(isas_here(), Conv3dShape{1, c, c + 3, 5, 6, 7, 3, 1, 1}, rng);
}

TEST_CASE("kernels conv3d: stride 2 with padding at every border, odd and even extents", "[kernels][conv3d]") {
  Rng rng(2);
  check_conv3d(isas_here(), Conv3dShape{2, 17, 18, 7, 6, 9, 3, 2, 1}, rng);
  check_conv3d(isas_here(), Conv3dShape{1, 8, 16, 8, 8, 8, 3, 2, 1}, rng);
  check_conv3d(isas_here(), Conv3dShape{1, 6, 9, 5, 7, 6, 3, 2, 0}, rng);
}

// The packed source of a gather carries the zero cells its taps read, per side and dimension
// (gather_margins), and pack_grid lays the grid out by them: x at offset lo, zeros elsewhere.
TEST_CASE("kernels conv3d: packed grids carry the margins the taps read (low and high per dimension)",
          "[kernels][conv3d]") {
  using conv3d_detail::BlockedGrid, conv3d_detail::GridMargins, conv3d_detail::gather_margins;
  struct Case {
    Conv3dShape s;
    bool transposed;
    int lo, hi[3];
  };
  const Case cases[] = {
      {{1, 4, 4, 8, 7, 6, 3, 1, 1}, false, 1, {1, 1, 1}},   // stride 1: one cell each side
      {{1, 4, 4, 16, 7, 6, 3, 2, 1}, false, 1, {0, 1, 0}},  // stride 2: even extents read no high cell
      {{1, 4, 4, 9, 8, 5, 3, 2, 0}, false, 0, {0, 0, 0}},   // no padding
      {{1, 4, 4, 6, 6, 6, 3, 1, 0}, true, 2, {2, 2, 2}},    // backward-data, k3 p0 s1
      {{1, 4, 4, 16, 7, 6, 3, 2, 1}, true, 0, {1, 0, 1}},   // backward-data, stride 2: (z + 1 - k) / 2 >= 0
      {{1, 4, 4, 9, 8, 5, 3, 2, 0}, true, 1, {1, 1, 1}},  // x cells the forward never reads get gradient 0
  };
  for (const Case& c : cases) {
    INFO(shape_name(c.s) << (c.transposed ? " transposed" : ""));
    const GridMargins m = gather_margins(c.s, c.transposed);
    CHECK(m.lo == c.lo);
    for (int i = 0; i < 3; ++i) CHECK(m.hi[i] == c.hi[i]);
  }
  Rng rng(30);
  const int N = 2, C = 19, D = 5, H = 4, W = 6, CBW = 16;  // a channel tail in the second block
  const GridMargins m = gather_margins(Conv3dShape{N, C, 8, D, H, W, 3, 2, 1}, false);  // lo 1, hi {1, 0, 0}
  REQUIRE((m.hi[0] == 1 && m.hi[1] == 0 && m.hi[2] == 0));
  const auto x = to_float(random_vec<double>(size_t(N) * C * D * H * W, rng));
  conv3d_detail::Workspace ws(0);
  const BlockedGrid g = conv3d_detail::pack_grid(x.data(), N, C, D, H, W, CBW, m, ws);
  REQUIRE((g.Z == D + 2 && g.Y == H + 1 && g.X == W + 1 && g.NB == 2));
  for (int n = 0; n < N; ++n)
    for (int c = 0; c < g.NB * CBW; ++c)
      for (int z = 0; z < g.Z; ++z)
        for (int y = 0; y < g.Y; ++y)
          for (int xx = 0; xx < g.X; ++xx) {
            const int sz = z - m.lo, sy = y - m.lo, sx = xx - m.lo;
            const bool inside = c < C && sz >= 0 && sz < D && sy >= 0 && sy < H && sx >= 0 && sx < W;
            const float want = inside ? x[(((size_t(n) * C + c) * D + sz) * H + sy) * W + sx] : 0.f;
            REQUIRE(g.data[n * g.batch() + (c / CBW) * g.block() + ((int64_t(z) * g.Y + y) * g.X + xx) * CBW +
                           c % CBW] == want);
          }
}

TEST_CASE("kernels conv3d: packed weights (both layouts, full and partial 16 x 16 chunks, VB 8 and 16)",
          "[kernels][conv3d]") {
  Rng rng(31);
  for (int VB : {8, 16}) {
    if (VB == 16 && best_isa() != Isa::avx512) continue;  // the AVX-512 kernels' layout
    for (auto [Cin, Cout] : {std::pair{32, 48}, {40, 16}, {16, 21}, {3, 32}})
      for (bool transposed : {false, true}) {
        INFO("VB " << VB << " Cin " << Cin << " Cout " << Cout << " transposed " << transposed);
        const Conv3dShape s{1, Cin, Cout, 4, 4, 4, 3, 1, 1};
        const int n_out = transposed ? Cin : Cout, n_in = transposed ? Cout : Cin;
        const int CBW = std::min(n_in, VB), OB = (n_out + VB - 1) / VB, SB = (n_in + CBW - 1) / CBW;
        const auto w = to_float(random_vec<double>(size_t(Cout) * Cin * 27, rng));
        std::vector<float> wp(size_t(OB) * SB * 27 * CBW * VB, NAN);
        conv3d_detail::pack_weights(s, w.data(), transposed, VB, CBW, OB, SB, wp.data());
        for (int ob = 0; ob < OB; ++ob)
          for (int sb = 0; sb < SB; ++sb)
            for (int k = 0; k < 27; ++k)
              for (int c = 0; c < CBW; ++c)
                for (int o = 0; o < VB; ++o) {
                  const int out = ob * VB + o, in = sb * CBW + c, oc = transposed ? in : out, ic = transposed ? out : in;
                  const float want = out < n_out && in < n_in ? w[(size_t(oc) * Cin + ic) * 27 + k] : 0.f;
                  REQUIRE(wp[(((size_t(ob) * SB + sb) * 27 + k) * CBW + c) * VB + o] == want);
                }
      }
  }
}

// Stride 2 (k3 p1) against the double reference: every extent 1 .. 9 and rows past a 16-position tile
// (odd and even: the parity classes of backward-data, rows and x positions no tap reaches), channel
// tails and one to five output blocks (the paired-tap tiles of one block, conv3d_simd.h; backward-data's
// short-row tiles of 4 x 4 blocks on classes of at most 4 positions), N 1 .. 3;
// backward-data both adding into gx and overwriting it (NaN-filled).
TEST_CASE("kernels conv3d: stride 2 edge sweep against the double reference", "[kernels][conv3d]") {
  Rng rng(12);
  const int channels[][2] = {{16, 16}, {19, 17}, {33, 16}, {16, 33}, {5, 20}, {48, 40}, {70, 18}};
  const int rows[] = {1, 2, 3, 4, 5, 6, 7, 8, 9, 31, 32, 33, 34};
  int i = 0;
  for (int W : rows)
    for (const auto& c : channels) {
      ++i;
      const Conv3dShape s{1 + i % 3, c[0], c[1], 1 + i % 9, 1 + (i / 3) % 9, W, 3, 2, 1};
      INFO(shape_name(s));
      const size_t nx = size_t(s.N) * s.Cin * s.D * s.H * s.W, nw = size_t(s.Cout) * s.Cin * 27;
      const size_t ny = size_t(s.N) * s.Cout * s.OD() * s.OH() * s.OW();
      const auto x = random_vec<double>(nx, rng), w = random_vec<double>(nw, rng), b = random_vec<double>(s.Cout, rng);
      const auto gy = random_vec<double>(ny, rng), gx0 = random_vec<double>(nx, rng), gw0 = random_vec<double>(nw, rng);
      std::vector<double> y_ref(ny), gx_ref = gx0, gx_new(nx, 0.0), gw_ref = gw0;
      conv3d_fwd_ref<double>(s, x.data(), w.data(), b.data(), y_ref.data());
      conv3d_bwd_data_ref<double>(s, gy.data(), w.data(), gx_ref.data());
      conv3d_bwd_data_ref<double>(s, gy.data(), w.data(), gx_new.data());
      conv3d_bwd_weights_ref<double>(s, x.data(), gy.data(), gw_ref.data(), nullptr);
      const auto xf = to_float(x), wf = to_float(w), bf = to_float(b), gyf = to_float(gy);
      for (Isa isa : isas_here()) {
        INFO(isa_name(isa));
        std::vector<float> y(ny, NAN), gx = to_float(gx0), gx_stored(nx, NAN), gw = to_float(gw0);
        REQUIRE(conv3d_fwd_simd(isa, s, xf.data(), wf.data(), bf.data(), y.data()));
        GENUDC_CHECK_CLOSE(y, to_float(y_ref), 2e-5 * std::sqrt(27.0 * s.Cin), 1e-5);
        REQUIRE(conv3d_bwd_data_simd(isa, s, gyf.data(), wf.data(), gx.data()));
        GENUDC_CHECK_CLOSE(gx, to_float(gx_ref), 2e-5 * std::sqrt(27.0 * s.Cout), 1e-5);
        REQUIRE(conv3d_bwd_data_simd(isa, s, gyf.data(), wf.data(), gx_stored.data(), true));
        GENUDC_CHECK_CLOSE(gx_stored, to_float(gx_new), 2e-5 * std::sqrt(27.0 * s.Cout), 1e-5);
        REQUIRE(conv3d_bwd_weights_simd(isa, s, xf.data(), gyf.data(), gw.data(), nullptr));
        GENUDC_CHECK_CLOSE(gw, to_float(gw_ref), 2e-5 * std::sqrt(double(ny / s.Cout)), 1e-5);
      }
    }
}

TEST_CASE("kernels conv3d: k1 (plain, stride 2, padded), k3 without padding", "[kernels][conv3d]") {
  Rng rng(3);
  check_conv3d(isas_here(), Conv3dShape{2, 20, 12, 3, 4, 5, 1, 1, 0}, rng);   // rows below 8: GEMM bwd-weights
  check_conv3d(isas_here(), Conv3dShape{2, 21, 35, 3, 2, 19, 1, 1, 0}, rng);  // blocked bwd-weights, tails
  check_conv3d(isas_here(), Conv3dShape{5, 24, 40, 4, 4, 4, 1, 1, 0}, rng);   // batch items in parallel, odd N
  check_conv3d(isas_here(), Conv3dShape{4, 64, 128, 8, 8, 8, 1, 1, 0}, rng);  // items in parallel above kSerialWork
  check_conv3d(isas_here(), Conv3dShape{1, 16, 33, 5, 6, 7, 1, 2, 0}, rng);
  check_conv3d(isas_here(), Conv3dShape{1, 7, 5, 3, 3, 4, 1, 1, 1}, rng);
  check_conv3d(isas_here(), Conv3dShape{2, 9, 17, 6, 5, 7, 3, 1, 0}, rng);
}

TEST_CASE("kernels conv3d: pointwise on NCDHW (conv3d_pointwise.h): voxel tails, row tiles, chunks", "[kernels][conv3d]") {
  Rng rng(11);
  check_conv3d(isas_here(), Conv3dShape{1, 1, 1, 1, 1, 1, 1, 1, 0}, rng);      // one voxel: a short column, a padded chunk
  check_conv3d(isas_here(), Conv3dShape{3, 7, 13, 3, 5, 7, 1, 1, 0}, rng);     // 105 voxels: a full and a short column
  check_conv3d(isas_here(), Conv3dShape{1, 96, 32, 4, 4, 8, 1, 1, 0}, rng);    // 128 voxels: whole columns and vectors
  check_conv3d(isas_here(), Conv3dShape{2, 9, 11, 5, 7, 11, 1, 1, 0}, rng);    // 385 voxels: chunks of 256 + 129
  check_conv3d(isas_here(), Conv3dShape{1, 130, 250, 2, 3, 3, 1, 1, 0}, rng);  // row tails of 6 / 4 / 2 outputs
  check_conv3d(isas_here(), Conv3dShape{5, 64, 64, 4, 4, 4, 1, 1, 0}, rng);    // the 4^3 latent, odd batch
  check_conv3d(isas_here(), Conv3dShape{2, 6, 5, 31, 33, 33, 1, 1, 0}, rng);   // >= 32^3: chunks of 4096 + 991
}

TEST_CASE("kernels conv3d: the Cin = 3 input layer and a long row (W > tile)", "[kernels][conv3d]") {
  Rng rng(4);
  check_conv3d(isas_here(), Conv3dShape{2, 3, 32, 6, 5, 9, 3, 1, 1}, rng);
  check_conv3d(isas_here(), Conv3dShape{1, 3, 20, 4, 3, 37, 3, 2, 1}, rng);
  check_conv3d(isas_here(), Conv3dShape{1, 32, 32, 3, 3, 41, 3, 1, 1}, rng);
}

TEST_CASE("kernels conv3d: output layers with fewer output channels than a vector (swapped backward-weights)",
          "[kernels][conv3d]") {
  Rng rng(8);
  check_conv3d(isas_here(), Conv3dShape{2, 16, 3, 6, 5, 9, 3, 1, 1}, rng);   // the 16 -> 3 output layer
  check_conv3d(isas_here(), Conv3dShape{1, 32, 8, 4, 7, 5, 3, 1, 1}, rng);   // 32 -> 8 (AVX2: not swapped)
  check_conv3d(isas_here(), Conv3dShape{2, 21, 5, 3, 4, 19, 3, 1, 1}, rng);  // channel tails, a row past a tile
  check_conv3d(isas_here(), Conv3dShape{1, 9, 7, 5, 3, 6, 3, 1, 1}, rng);    // Cin below the vector too
  // Cout <= 4: the direct forward on AVX-512 (positions in the lanes): 1 to 4 outputs, odd H (a
  // one-row tile), rows of 1 .. 2 tiles with masked tails, Cin = 4 (the smallest it takes)
  check_conv3d(isas_here(), Conv3dShape{1, 8, 1, 3, 3, 40, 3, 1, 1}, rng);
  check_conv3d(isas_here(), Conv3dShape{2, 16, 2, 4, 5, 33, 3, 1, 1}, rng);
  check_conv3d(isas_here(), Conv3dShape{1, 4, 4, 5, 3, 17, 3, 1, 1}, rng);
  check_conv3d(isas_here(), Conv3dShape{2, 19, 3, 3, 1, 1, 3, 1, 1}, rng);
}

TEST_CASE("kernels conv3d: rows of at most 4 positions (the short-row tiles) with 2 to 6 output blocks",
          "[kernels][conv3d]") {
  Rng rng(7);
  check_conv3d(isas_here(), Conv3dShape{2, 20, 64, 3, 4, 4, 3, 1, 1}, rng);   // fwd: 4 blocks, rows of 4
  check_conv3d(isas_here(), Conv3dShape{1, 66, 70, 4, 3, 3, 3, 1, 1}, rng);   // 5 blocks (tail 1, channel tail)
  check_conv3d(isas_here(), Conv3dShape{2, 96, 33, 2, 3, 1, 3, 1, 1}, rng);   // bwd-data: 6 blocks, rows of 1
  check_conv3d(isas_here(), Conv3dShape{1, 64, 65, 5, 6, 7, 3, 2, 1}, rng);   // stride 2: fwd rows of 4
  check_conv3d(isas_here(), Conv3dShape{1, 67, 20, 4, 4, 3, 3, 2, 1}, rng);   // stride 2: bwd-data classes of 2 and 1
  // stride 2, the forward reading x unpacked (conv3d_fast.cpp fwd_reads_x_unpacked): 4 + 2 blocks, and
  // one output plane and row (every tap of kd, kh = 0 skipped)
  check_conv3d(isas_here(), Conv3dShape{2, 32, 96, 4, 6, 8, 3, 2, 1}, rng);
  check_conv3d(isas_here(), Conv3dShape{3, 16, 32, 2, 2, 8, 3, 2, 1}, rng);
  check_conv3d(isas_here(), Conv3dShape{1, 64, 64, 4, 4, 4, 3, 1, 0}, rng);   // no padding: rows of 2 / full conv rows
}

// Stride 2 with one or two output blocks: each thread packs the source planes its slabs read, a window
// of planes at a time (conv3d_fast.cpp src_window, GatherPlanT::pack_src): several windows an item
// (forward: x planes of 70 KiB, 3 output planes a window; backward-data: 6 blocks of gy, 4 gx planes a
// window; at 2 threads thread 1's first window starts inside the item), windows cut short, two blocks
// with a channel tail and odd extents (41 KiB planes, 5 output planes a window).
TEST_CASE("kernels conv3d: stride 2, the source packed by each thread a window of planes at a time",
          "[kernels][conv3d]") {
  Rng rng(17);
  check_conv3d(isas_here(), Conv3dShape{1, 16, 32, 14, 32, 32, 3, 2, 1}, rng);  // fwd: 7 planes, windows of 3
  check_conv3d(isas_here(), Conv3dShape{1, 32, 96, 8, 32, 32, 3, 2, 1}, rng);   // bwd-data: windows of 4
  check_conv3d(isas_here(), Conv3dShape{1, 19, 17, 21, 15, 17, 3, 2, 1}, rng);  // fwd: windows of 5
}

TEST_CASE("kernels conv3d: at most 4 output channels (forward with positions per vector), tails and padding",
          "[kernels][conv3d]") {
  Rng rng(8);
  check_conv3d(isas_here(), Conv3dShape{2, 5, 3, 5, 11, 19, 3, 1, 1}, rng);   // 11 rows: a group of 8 and a tail of 3
  check_conv3d(isas_here(), Conv3dShape{1, 16, 1, 4, 9, 17, 3, 1, 0}, rng);   // no padding: 7 x 15 outputs per plane
  check_conv3d(isas_here(), Conv3dShape{1, 3, 4, 3, 7, 33, 3, 1, 1}, rng);    // 4 outputs (6-row groups), 3 vectors
  check_conv3d(isas_here(), Conv3dShape{1, 17, 2, 6, 6, 6, 3, 1, 1}, rng);    // rows shorter than a vector
}

TEST_CASE("kernels conv3d: every shape genudc bench ops measures, at its test size", "[kernels][conv3d]") {
  Rng rng(6);
  for (const ConvCase& c : bench_conv3d_shapes()) {
    INFO(c.name);
    check_conv3d(isas_here(), conv3d_test_size(c.shape), rng);
  }
}

TEST_CASE("kernels conv3d: backward-data overwriting gx equals zeroing it and adding", "[kernels][conv3d]") {
  Rng rng(9);
  // pointwise (GEMM; 130 x 66 channels: the bf16 GEMM under bf16), k3 s1, stride 2 (rows and positions no
  // tap reaches), k1 s2 and k3 p0 (gather), Cin = 3
  for (const Conv3dShape& s : {Conv3dShape{2, 20, 12, 3, 4, 5, 1, 1, 0}, Conv3dShape{2, 130, 66, 3, 4, 5, 1, 1, 0},
                               Conv3dShape{1, 19, 33, 5, 6, 7, 3, 1, 1},
                               Conv3dShape{2, 17, 18, 7, 6, 9, 3, 2, 1}, Conv3dShape{1, 16, 33, 5, 6, 7, 1, 2, 0},
                               Conv3dShape{1, 9, 17, 6, 5, 7, 3, 1, 0}, Conv3dShape{1, 3, 20, 4, 3, 37, 3, 2, 1}}) {
    INFO(shape_name(s));
    const size_t nx = size_t(s.N) * s.Cin * s.D * s.H * s.W, nw = size_t(s.Cout) * s.Cin * s.K * s.K * s.K;
    const auto w = random_vec<float>(nw, rng), gy = random_vec<float>(size_t(s.N) * s.Cout * s.OD() * s.OH() * s.OW(), rng);
    for (Isa isa : isas_here()) {
      INFO(isa_name(isa));
      std::vector<float> added(nx, 0.f), stored(nx, NAN);
      REQUIRE(conv3d_bwd_data_simd(isa, s, gy.data(), w.data(), added.data()));
      REQUIRE(conv3d_bwd_data_simd(isa, s, gy.data(), w.data(), stored.data(), true));
      CHECK(stored == added);
    }
    for (Precision prec : {Precision::fp32, Precision::bf16}) {
      std::vector<float> added(nx, 0.f), stored(nx, NAN);
      conv3d_bwd_data(s, gy.data(), w.data(), added.data(), prec);
      conv3d_bwd_data_overwrite(s, gy.data(), w.data(), stored.data(), prec);
      CHECK(std::memcmp(stored.data(), added.data(), nx * sizeof(float)) == 0);  // the bits (signs of zeros too)
    }
  }
}

TEST_CASE("kernels conv3d: backward-weights overwriting gw equals zeroing it and adding", "[kernels][conv3d]") {
  Rng rng(12);
  // pointwise (NCDHW kernel; short 4^3 rows: GEMMs per item), Winograd (>= 128 tiles, 17 input channels),
  // Cout <= 4 (small-out kernel; rows over 8: its bf16 kernel under bf16), Cout < 16 < Cin (swapped), the
  // blocked direct kernel at 4^3 and stride 2
  for (const Conv3dShape& s : {Conv3dShape{2, 20, 12, 3, 4, 9, 1, 1, 0}, Conv3dShape{2, 130, 66, 4, 4, 4, 1, 1, 0},
                               Conv3dShape{2, 17, 20, 8, 8, 16, 3, 1, 1}, Conv3dShape{1, 19, 3, 5, 6, 7, 3, 1, 1},
                               Conv3dShape{2, 19, 3, 4, 5, 11, 3, 1, 1},
                               Conv3dShape{1, 20, 8, 5, 6, 7, 3, 1, 1}, Conv3dShape{1, 40, 36, 4, 4, 4, 3, 1, 1},
                               Conv3dShape{2, 17, 18, 7, 6, 9, 3, 2, 1}, Conv3dShape{1, 9, 17, 6, 5, 7, 3, 1, 0}}) {
    INFO(shape_name(s));
    const size_t nx = size_t(s.N) * s.Cin * s.D * s.H * s.W, nw = size_t(s.Cout) * s.Cin * s.K * s.K * s.K;
    const auto x = random_vec<float>(nx, rng), gy = random_vec<float>(size_t(s.N) * s.Cout * s.OD() * s.OH() * s.OW(), rng);
    auto same_bits = [nw](const std::vector<float>& a, const std::vector<float>& b) {
      return std::memcmp(a.data(), b.data(), nw * sizeof(float)) == 0;  // signs of zeros too
    };
    for (Isa isa : isas_here()) {
      INFO(isa_name(isa));
      std::vector<float> added(nw, 0.f), stored(nw, NAN);
      REQUIRE(conv3d_bwd_weights_simd(isa, s, x.data(), gy.data(), added.data(), nullptr));
      REQUIRE(conv3d_bwd_weights_simd(isa, s, x.data(), gy.data(), stored.data(), nullptr, true));
      CHECK(same_bits(stored, added));
    }
    for (Precision prec : {Precision::fp32, Precision::bf16}) {
      INFO((prec == Precision::bf16 ? "bf16" : "fp32"));
      std::vector<float> added(nw, 0.f), stored(nw, NAN), gb_added(s.Cout, 0.5f), gb_stored(s.Cout, 0.5f);
      conv3d_bwd_weights(s, x.data(), gy.data(), added.data(), gb_added.data(), prec);
      conv3d_bwd_weights(s, x.data(), gy.data(), stored.data(), gb_stored.data(), prec, true);
      CHECK(same_bits(stored, added));
      CHECK(gb_stored == gb_added);  // gb still accumulates
    }
    using conv3d_detail::winograd_wgrad, conv3d_detail::winograd_wgrad_bf16;
    if (best_isa() == Isa::avx512 && conv3d_detail::winograd_wgrad_accepts(s)) {  // Winograd whatever the rule
      std::vector<float> added(nw, 0.f), stored(nw, NAN);
      winograd_wgrad(s, x.data(), gy.data(), added.data());
      winograd_wgrad(s, x.data(), gy.data(), stored.data(), 1, true);
      CHECK(same_bits(stored, added));
      if (has_avx512_bf16()) {
        std::vector<float> added16(nw, 0.f), stored16(nw, NAN);
        REQUIRE(winograd_wgrad_bf16(s, x.data(), gy.data(), added16.data()));
        REQUIRE(winograd_wgrad_bf16(s, x.data(), gy.data(), stored16.data(), 1, true));
        CHECK(same_bits(stored16, added16));
      }
    }
  }
}

TEST_CASE("kernels conv3d: where backward-data adds last, += onto gx is gx + the overwrite, bit for bit",
          "[kernels][conv3d]") {
  Rng rng(11);
  // pointwise on the fp32 GEMM grid (8^3 .. 32^3) and off it (the NCDHW product: latent rows, and a grid of
  // 32^3 with a short last column), with the bf16 GEMM's channel pairs; Winograd (fp32 and bf16); the gather
  // kernels: no padding, stride 2 (odd and even extents, taps that reach no row, source blocks past one, few
  // outputs), the Cin = 3 input conv's shape
  const std::vector<Conv3dShape> cases = {
      Conv3dShape{2, 130, 66, 8, 8, 9, 1, 1, 0}, Conv3dShape{2, 20, 12, 8, 9, 8, 1, 1, 0},
      Conv3dShape{2, 130, 66, 3, 4, 5, 1, 1, 0}, Conv3dShape{1, 13, 7, 33, 33, 31, 1, 1, 0},
      Conv3dShape{2, 33, 40, 6, 5, 7, 3, 1, 1},  Conv3dShape{1, 9, 17, 6, 5, 7, 3, 1, 0},
      Conv3dShape{1, 32, 32, 12, 10, 14, 3, 2, 1}, Conv3dShape{2, 17, 40, 9, 7, 11, 3, 2, 1},
      Conv3dShape{1, 40, 3, 8, 9, 10, 3, 2, 1},  Conv3dShape{1, 5, 6, 7, 6, 9, 3, 2, 0},
      Conv3dShape{1, 32, 3, 10, 9, 12, 3, 1, 1}, Conv3dShape{1, 16, 16, 4, 4, 4, 3, 2, 1}};
  for (const Conv3dShape& s : cases)
    for (Precision prec : {Precision::fp32, Precision::bf16}) {
      INFO(shape_name(s) << (prec == Precision::bf16 ? " bf16" : " fp32"));
      REQUIRE(conv3d_bwd_data_adds_last(s, prec));
      const size_t nx = size_t(s.N) * s.Cin * s.D * s.H * s.W, nw = size_t(s.Cout) * s.Cin * s.K * s.K * s.K;
      const auto w = random_vec<float>(nw, rng), gy = random_vec<float>(size_t(s.N) * s.Cout * s.OD() * s.OH() * s.OW(), rng);
      const auto gx0 = random_vec<float>(nx, rng);
      std::vector<float> added = gx0, stored(nx, NAN);
      conv3d_bwd_data(s, gy.data(), w.data(), added.data(), prec);
      conv3d_bwd_data_overwrite(s, gy.data(), w.data(), stored.data(), prec);
      for (size_t i = 0; i < nx; ++i) stored[i] = gx0[i] + stored[i];
      CHECK(std::memcmp(stored.data(), added.data(), nx * sizeof(float)) == 0);
    }
}

TEST_CASE("kernels conv3d: the pointwise backward in one pass has the bits of the NCDHW backward kernels",
          "[kernels][conv3d]") {
  Rng rng(12);
  auto same_bits = [](const std::vector<float>& a, const std::vector<float>& b) {
    return a.size() == b.size() && std::memcmp(a.data(), b.data(), a.size() * sizeof(float)) == 0;
  };
  // grids of 32^3 and over: a short last column, two items, the narrow data tile (Cout 100), past the separate
  // backward-weights' kPointwiseWgradPairs (65 x 64) up to 12288 pairs; not taken past them or below 32^3
  const std::vector<std::pair<Conv3dShape, bool>> cases = {
      {Conv3dShape{1, 13, 7, 33, 33, 31, 1, 1, 0}, true},    {Conv3dShape{2, 20, 12, 32, 32, 32, 1, 1, 0}, true},
      {Conv3dShape{1, 20, 100, 32, 32, 33, 1, 1, 0}, true},  {Conv3dShape{1, 65, 64, 32, 32, 32, 1, 1, 0}, true},
      {Conv3dShape{1, 97, 128, 32, 32, 32, 1, 1, 0}, false}, {Conv3dShape{2, 20, 12, 16, 16, 16, 1, 1, 0}, false}};
  for (const auto& [s, takes] : cases) {
    INFO(shape_name(s));
    const bool wgrad_bf16 = int64_t(s.Cin) * s.Cout > 6144;  // conv3d_fast.cpp pointwise_wgrad_in_bf16 at 32^3
    CHECK(conv3d_bwd_pointwise_takes(s) == takes);
    CHECK(conv3d_bwd_pointwise_takes(s, Precision::bf16) == (takes && (!wgrad_bf16 || !has_avx512_bf16())));
    if (!takes) continue;
    const size_t nx = size_t(s.N) * s.Cin * s.D * s.H * s.W, nw = size_t(s.Cout) * s.Cin;
    const auto x = random_vec<float>(nx, rng), w = random_vec<float>(nw, rng), gx0 = random_vec<float>(nx, rng);
    const auto gy = random_vec<float>(size_t(s.N) * s.Cout * s.D * s.H * s.W, rng), gb0 = random_vec<float>(s.Cout, rng);
    std::vector<float> gx_ref = gx0, gw_ref(nw, 0.f), gb_ref = gb0, stored(nx, NAN);
    conv3d_detail::pointwise_bwd_data_simd(best_isa(), s, gy.data(), w.data(), gx_ref.data(), false);
    conv3d_detail::pointwise_bwd_data_simd(best_isa(), s, gy.data(), w.data(), stored.data(), true);
    conv3d_detail::pointwise_bwd_weights_simd(best_isa(), s, x.data(), gy.data(), gw_ref.data());
    conv3d_detail::add_bias_grad(s, gy.data(), gb_ref.data());
    std::vector<float> gx_f = gx0, gw_f(nw, 0.f), gb_f = gb0;  // the float reference, to tolerances
    conv3d_bwd_data_ref<float>(s, gy.data(), w.data(), gx_f.data());
    conv3d_bwd_weights_ref<float>(s, x.data(), gy.data(), gw_f.data(), gb_f.data());
    const double tol_w = 2e-5 * std::sqrt(double(s.N) * s.D * s.H * s.W);
    for (Precision prec : {Precision::fp32, Precision::bf16}) {
      if (!conv3d_bwd_pointwise_takes(s, prec)) continue;
      INFO((prec == Precision::bf16 ? "bf16" : "fp32"));
      for (bool overwrite_gx : {false, true}) {
        std::vector<float> gx = overwrite_gx ? std::vector<float>(nx, NAN) : gx0, gw(nw, NAN), gb = gb0;
        conv3d_bwd_pointwise(s, x.data(), gy.data(), w.data(), gx.data(), overwrite_gx, gw.data(), gb.data(), prec);
        CHECK(same_bits(gx, overwrite_gx ? stored : gx_ref));
        CHECK(same_bits(gw, gw_ref));
        CHECK(same_bits(gb, gb_ref));
        if (!overwrite_gx) GENUDC_CHECK_CLOSE(gx, gx_f, 2e-5 * std::sqrt(double(s.Cout)), 1e-5);
        GENUDC_CHECK_CLOSE(gw, gw_f, tol_w, 1e-5);
      }
    }
  }
}

TEST_CASE("kernels conv3d: on the 2x upsampling of x, packed from x, the same bits as upsampling first",
          "[kernels][conv3d]") {
  Rng rng(10);
  auto check = [&rng](const Conv3dShape& s, Precision prec) {
    INFO(shape_name(s));
    const size_t nlow = size_t(s.N) * s.Cin * (s.D / 2) * (s.H / 2) * (s.W / 2), nw = size_t(s.Cout) * s.Cin * 27;
    const size_t ny = size_t(s.N) * s.Cout * s.OD() * s.OH() * s.OW();
    const auto x = random_vec<float>(nlow, rng), w = random_vec<float>(nw, rng), b = random_vec<float>(s.Cout, rng);
    const auto gy = random_vec<float>(ny, rng);
    std::vector<float> up(nlow * 8);
    upsample2x_fwd_ref<float>(int64_t(s.N) * s.Cin, s.D / 2, s.H / 2, s.W / 2, x.data(), up.data());
    std::vector<float> y_ref(ny), y(ny, NAN), gw_ref(nw, 0.f), gb_ref(s.Cout, 0.f), gw(nw, 0.f), gb(s.Cout, 0.f);
    conv3d_fwd(s, up.data(), w.data(), b.data(), y_ref.data(), prec);
    REQUIRE(conv3d_fwd_upsampled(s, x.data(), w.data(), b.data(), y.data(), prec));
    CHECK(y == y_ref);
    conv3d_bwd_weights(s, up.data(), gy.data(), gw_ref.data(), gb_ref.data(), prec);
    REQUIRE(conv3d_bwd_weights_upsampled(s, x.data(), gy.data(), gw.data(), gb.data(), prec));
    CHECK(gw == gw_ref);
    CHECK(gb == gb_ref);
  };
  // s: the conv on the upsampled grid. Channel tails, Cout below the vector (swapped backward-weights),
  // long rows, stride 2, no padding.
  for (const Conv3dShape& s : {Conv3dShape{2, 17, 18, 6, 4, 8, 3, 1, 1}, Conv3dShape{1, 16, 3, 8, 8, 8, 3, 1, 1},
                               Conv3dShape{1, 5, 20, 4, 6, 38, 3, 1, 1}, Conv3dShape{1, 16, 16, 8, 6, 10, 3, 2, 1},
                               Conv3dShape{1, 9, 17, 6, 4, 6, 3, 1, 0}})
    check(s, Precision::fp32);
  // bf16 where its dispatch runs bf16 Winograd in both passes (>= 32 channels, 512 positions, 64 tiles;
  // a channel tail): conv3d_fwd and conv3d_bwd_weights under bf16 on the upsampled x
  if (has_avx512_bf16())
    for (const Conv3dShape& s : {Conv3dShape{2, 32, 32, 8, 6, 10, 3, 1, 1}, Conv3dShape{1, 33, 40, 8, 8, 12, 3, 1, 1}})
      check(s, Precision::bf16);
  // refused, touching nothing: the pointwise shape, odd extents, bf16 operands
  std::vector<float> buf(4096, 1.f), out(4096, 2.f);
  CHECK_FALSE(conv3d_fwd_upsampled(Conv3dShape{1, 4, 4, 4, 4, 4, 1, 1, 0}, buf.data(), buf.data(), nullptr, out.data()));
  CHECK_FALSE(conv3d_fwd_upsampled(Conv3dShape{1, 4, 4, 5, 4, 4, 3, 1, 1}, buf.data(), buf.data(), nullptr, out.data()));
  CHECK_FALSE(conv3d_bwd_weights_upsampled(Conv3dShape{1, 4, 4, 4, 4, 4, 3, 1, 1}, buf.data(), buf.data(), out.data(),
                                           nullptr, Precision::bf16));
  CHECK(out == std::vector<float>(4096, 2.f));
}

TEST_CASE("kernels conv3d: same result on 1 and 2 threads", "[kernels][conv3d]") {
  Rng rng(5);
  // a plain shape, the short-row tile (4^3, 64 -> 72), stride 2 (and its paired-tap tiles of one
  // output block; backward-data's short-row tiles on 8-wide rows, 72 -> 24; the forward's passes over 4
  // planes of 4-wide rows and a tail plane, 24 -> 72), whose backward-weights tiles span
  // planes and batch items, one output block (the kw-fused tiles) and 3 outputs (positions per vector);
  // pointwise convs (the diffusion's qkv 1x1 at 4^3, an odd batch; chunks of 256 voxels and a tail; items
  // in parallel above kSerialWork: 2 per thread; one column at batch 1, its output rows split between the
  // threads, a full column and a short one)
  for (const Conv3dShape& s : {Conv3dShape{2, 24, 40, 6, 7, 8, 3, 1, 1}, Conv3dShape{4, 64, 72, 4, 4, 4, 3, 1, 1},
                               Conv3dShape{3, 40, 64, 5, 4, 7, 3, 2, 1}, Conv3dShape{3, 16, 16, 7, 6, 33, 3, 2, 1},
                               Conv3dShape{3, 72, 24, 6, 8, 8, 3, 2, 1}, Conv3dShape{2, 24, 72, 10, 8, 8, 3, 2, 1},
                               Conv3dShape{2, 16, 32, 14, 32, 32, 3, 2, 1}, Conv3dShape{2, 32, 96, 12, 32, 32, 3, 2, 1},
                               Conv3dShape{2, 16, 16, 5, 6, 19, 3, 1, 1},
                               Conv3dShape{2, 16, 3, 5, 6, 19, 3, 1, 1}, Conv3dShape{8, 64, 192, 4, 4, 4, 1, 1, 0},
                               Conv3dShape{3, 32, 40, 8, 8, 8, 1, 1, 0}, Conv3dShape{2, 64, 48, 11, 11, 13, 1, 1, 0},
                               Conv3dShape{4, 64, 128, 8, 8, 8, 1, 1, 0}, Conv3dShape{1, 256, 200, 4, 4, 4, 1, 1, 0},
                               Conv3dShape{1, 130, 66, 3, 4, 5, 1, 1, 0}}) {
    INFO(shape_name(s));
    const size_t nx = size_t(s.N) * s.Cin * s.D * s.H * s.W, nw = size_t(s.Cout) * s.Cin * s.K * s.K * s.K;
    const size_t ny = size_t(s.N) * s.Cout * s.OD() * s.OH() * s.OW();
    const auto x = random_vec<float>(nx, rng), w = random_vec<float>(nw, rng), gy = random_vec<float>(ny, rng);
    CHECK(conv3d_all_outputs(s, x, w, gy, 1, Precision::fp32) == conv3d_all_outputs(s, x, w, gy, 2, Precision::fp32));
  }
}
