// Reference kernels: hand-computed tiny cases, the accumulate contracts, and a double-precision
// central-difference check of every reference backward (random projection of the output).
#include <catch2/catch.hpp>

#include <cmath>
#include <vector>

#include "tensor/kernels/attention.h"
#include "tensor/kernels/conv3d.h"
#include "tensor/kernels/gemm.h"
#include "tensor/kernels/group_norm.h"
#include "test_kernels_util.h"

using namespace genudc;
using namespace genudc::testing;

TEST_CASE("kernels ref: conv3d all-ones 3^3, k3 pad1 counts the taps inside", "[kernels][ref]") {
  // With x = 1 and w = 1, y at an output position = number of taps landing inside the volume:
  // the product over axes of (3 - [at a border]) -> corner 8, face centre 18, centre 27.
  Conv3dShape s{1, 1, 1, 3, 3, 3, 3, 1, 1};
  std::vector<float> x(27, 1.f), w(27, 1.f), y(27, NAN);
  const float b = 0.5f;
  conv3d_fwd_ref<float>(s, x.data(), w.data(), &b, y.data());
  CHECK(y[0] == 8.5f);
  CHECK(y[13] == 27.5f);
  CHECK(y[4] == 18.5f);  // (d0, h1, w1): only d is at a border
  // Stride 2 on 3^3 with pad 1: OD = 2, outputs sit at input coords 0 and 2, i.e. corners -> 8 each.
  s.stride = 2;
  std::vector<float> y2(8, NAN);
  conv3d_fwd_ref<float>(s, x.data(), w.data(), nullptr, y2.data());
  for (float v : y2) CHECK(v == 8.f);
  // bwd_data with gy = 1 (stride 1) is the same count by symmetry, added to what gx held.
  s.stride = 1;
  std::vector<float> gy(27, 1.f), gx(27, 1.f);
  conv3d_bwd_data_ref<float>(s, gy.data(), w.data(), gx.data());
  CHECK(gx[0] == 9.f);
  CHECK(gx[13] == 28.f);
  // bwd_weights with x = gy = 1: tap (kd, kh, kw) sees prod over axes (3 - |k - 1|) positions.
  std::vector<float> gw(27, 0.f);
  float gb = 2.f;
  conv3d_bwd_weights_ref<float>(s, x.data(), gy.data(), gw.data(), &gb);
  CHECK(gw[0] == 8.f);
  CHECK(gw[13] == 27.f);
  CHECK(gw[1] == 12.f);  // (0, 0, 1): 2 * 2 * 3
  CHECK(gb == 29.f);
}

TEST_CASE("kernels ref: conv3d k1 mixes channels per voxel", "[kernels][ref]") {
  // Cin = 2, Cout = 1, 1x1x2 volume: y = 2 * x0 - x1 + 1.
  Conv3dShape s{1, 2, 1, 1, 1, 2, 1, 1, 0};
  std::vector<float> x = {1, 2, 10, 20}, w = {2, -1}, y(2, NAN);
  const float b = 1.f;
  conv3d_fwd_ref<float>(s, x.data(), w.data(), &b, y.data());
  CHECK(y[0] == 2 * 1 - 10 + 1);
  CHECK(y[1] == 2 * 2 - 20 + 1);
}

TEST_CASE("kernels ref: conv3d backward matches central differences (double)", "[kernels][ref]") {
  Rng rng(7);
  for (const Conv3dShape s : {Conv3dShape{2, 3, 2, 5, 4, 3, 3, 2, 1}, Conv3dShape{1, 2, 3, 3, 4, 5, 3, 1, 0},
                              Conv3dShape{2, 2, 3, 3, 3, 2, 1, 2, 0}}) {
    INFO("N" << s.N << " Cin" << s.Cin << " Cout" << s.Cout << " " << s.D << "x" << s.H << "x" << s.W << " k"
             << s.K << " s" << s.stride << " p" << s.pad);
    const size_t nx = size_t(s.N) * s.Cin * s.D * s.H * s.W, nw = size_t(s.Cout) * s.Cin * s.K * s.K * s.K;
    const size_t ny = size_t(s.N) * s.Cout * s.OD() * s.OH() * s.OW();
    auto x = random_vec<double>(nx, rng), w = random_vec<double>(nw, rng), b = random_vec<double>(s.Cout, rng);
    const auto R = random_vec<double>(ny, rng);
    auto fwd = [&] {
      std::vector<double> y(ny);
      conv3d_fwd_ref<double>(s, x.data(), w.data(), b.data(), y.data());
      return y;
    };
    auto gx = random_vec<double>(nx, rng), gw = random_vec<double>(nw, rng), gb = random_vec<double>(s.Cout, rng);
    const auto gx0 = gx, gw0 = gw, gb0 = gb;  // backward accumulates onto these
    conv3d_bwd_data_ref<double>(s, R.data(), w.data(), gx.data());
    conv3d_bwd_weights_ref<double>(s, x.data(), R.data(), gw.data(), gb.data());
    auto add = [](std::vector<double> a, const std::vector<double>& c) {
      for (size_t i = 0; i < a.size(); ++i) a[i] += c[i];
      return a;
    };
    GENUDC_CHECK_CLOSE(gx, add(gx0, numeric_grad(x, R, fwd)), 1e-7, 1e-6);
    GENUDC_CHECK_CLOSE(gw, add(gw0, numeric_grad(w, R, fwd)), 1e-7, 1e-6);
    GENUDC_CHECK_CLOSE(gb, add(gb0, numeric_grad(b, R, fwd)), 1e-7, 1e-6);
  }
}

TEST_CASE("kernels ref: gemm 2x3 @ 3x2 in all four storage orders, alpha, beta", "[kernels][ref]") {
  // A = [[1 2 3] [4 5 6]], B = [[1 0] [0 1] [2 -1]]  ->  A @ B = [[7 -1] [16 -1]]
  const std::vector<float> A = {1, 2, 3, 4, 5, 6}, At = {1, 4, 2, 5, 3, 6};
  const std::vector<float> B = {1, 0, 0, 1, 2, -1}, Bt = {1, 0, 2, 0, 1, -1};
  const std::vector<float> want = {7, -1, 16, -1};
  for (int ta = 0; ta < 2; ++ta)
    for (int tb = 0; tb < 2; ++tb) {
      std::vector<float> C(4, NAN);  // beta = 0 must overwrite NaN
      gemm_ref<float>(ta, tb, 2, 2, 3, 1.f, ta ? At.data() : A.data(), ta ? 2 : 3, tb ? Bt.data() : B.data(),
                      tb ? 3 : 2, 0.f, C.data(), 2);
      CHECK(C == want);
    }
  std::vector<float> C = {1, 1, 1, 1};
  gemm_ref<float>(false, false, 2, 2, 3, 2.f, A.data(), 3, B.data(), 2, 0.5f, C.data(), 2);
  CHECK(C == std::vector<float>{14.5f, -1.5f, 32.5f, -1.5f});
}

TEST_CASE("kernels ref: attention two tokens, hand-computed softmax", "[kernels][ref]") {
  // Dh = 1, scale = 1, q_i = 1, k = (0, ln 3): scores (0, ln 3) -> p = (1/4, 3/4), lse = ln 4.
  const AttentionShape s{1, 1, 2, 1.f};
  const std::vector<float> q = {1, 1}, k = {0, std::log(3.f)}, v = {4, 8};
  std::vector<float> o(2, NAN), lse(2, NAN);
  attention_fwd_ref<float>(s, q.data(), k.data(), v.data(), o.data(), lse.data());
  CHECK(o[0] == Approx(0.25 * 4 + 0.75 * 8));
  CHECK(o[1] == Approx(7.0));
  CHECK(lse[0] == Approx(std::log(4.0)));
}

TEST_CASE("kernels ref: attention backward matches central differences (double)", "[kernels][ref]") {
  Rng rng(11);
  const AttentionShape s{2, 3, 5, 0.7f};
  const size_t n = size_t(s.B) * s.Dh * s.T;
  auto q = random_vec<double>(n, rng), k = random_vec<double>(n, rng), v = random_vec<double>(n, rng);
  const auto R = random_vec<double>(n, rng);
  std::vector<double> o(n), lse(size_t(s.B) * s.T);
  auto fwd = [&] {
    std::vector<double> out(n), l(size_t(s.B) * s.T);
    attention_fwd_ref<double>(s, q.data(), k.data(), v.data(), out.data(), l.data());
    return out;
  };
  attention_fwd_ref<double>(s, q.data(), k.data(), v.data(), o.data(), lse.data());
  std::vector<double> gq(n, 1.0), gk(n, 1.0), gv(n, 1.0);  // accumulate onto 1
  attention_bwd_ref<double>(s, q.data(), k.data(), v.data(), o.data(), lse.data(), R.data(), gq.data(), gk.data(),
                            gv.data());
  auto plus1 = [](std::vector<double> a) {
    for (auto& e : a) e += 1.0;
    return a;
  };
  GENUDC_CHECK_CLOSE(gq, plus1(numeric_grad(q, R, fwd)), 1e-7, 1e-6);
  GENUDC_CHECK_CLOSE(gk, plus1(numeric_grad(k, R, fwd)), 1e-7, 1e-6);
  GENUDC_CHECK_CLOSE(gv, plus1(numeric_grad(v, R, fwd)), 1e-7, 1e-6);
}

TEST_CASE("kernels ref: group norm of (1, 2, 3) / (0, 0) by hand, silu flag", "[kernels][ref]") {
  // One group of 3 values 1, 2, 3: mean 2, var 2/3 -> xhat = (-1, 0, 1) / sqrt(2/3 + eps).
  GroupNormShape s{1, 1, 1, 3, 0.f, false};
  const std::vector<float> x = {1, 2, 3};
  const float gamma = 2.f, beta = 1.f;
  std::vector<float> y(3, NAN), mean(1, NAN), rstd(1, NAN);
  group_norm_fwd_ref<float>(s, x.data(), &gamma, &beta, y.data(), mean.data(), rstd.data());
  const double r = 1.0 / std::sqrt(2.0 / 3.0);
  CHECK(mean[0] == Approx(2.0));
  CHECK(rstd[0] == Approx(r));
  CHECK(y[0] == Approx(-2 * r + 1));
  CHECK(y[1] == Approx(1.0));
  CHECK(y[2] == Approx(2 * r + 1));
  s.silu = true;
  group_norm_fwd_ref<float>(s, x.data(), &gamma, &beta, y.data(), mean.data(), rstd.data());
  const double z = 2 * r + 1;
  CHECK(y[2] == Approx(z / (1 + std::exp(-z))));
}

TEST_CASE("kernels ref: group norm backward matches central differences (double)", "[kernels][ref]") {
  Rng rng(5);
  for (bool silu : {false, true}) {
    INFO("silu " << silu);
    const GroupNormShape s{2, 6, 3, 7, 1e-5f, silu};
    const size_t n = size_t(s.N) * s.C * s.S;
    auto x = random_vec<double>(n, rng), gamma = random_vec<double>(s.C, rng), beta = random_vec<double>(s.C, rng);
    const auto R = random_vec<double>(n, rng);
    std::vector<double> mean(s.N * s.G), rstd(s.N * s.G);
    auto fwd = [&] {
      std::vector<double> y(n), m(s.N * s.G), r(s.N * s.G);
      group_norm_fwd_ref<double>(s, x.data(), gamma.data(), beta.data(), y.data(), m.data(), r.data());
      return y;
    };
    std::vector<double> y(n);
    group_norm_fwd_ref<double>(s, x.data(), gamma.data(), beta.data(), y.data(), mean.data(), rstd.data());
    std::vector<double> gx(n, 0.5), gg(s.C, 0.5), gbe(s.C, 0.5);  // accumulate onto 0.5
    group_norm_bwd_ref<double>(s, x.data(), gamma.data(), beta.data(), mean.data(), rstd.data(), R.data(), gx.data(),
                               gg.data(), gbe.data());
    auto plus = [](std::vector<double> a) {
      for (auto& e : a) e += 0.5;
      return a;
    };
    GENUDC_CHECK_CLOSE(gx, plus(numeric_grad(x, R, fwd)), 1e-7, 1e-5);
    GENUDC_CHECK_CLOSE(gg, plus(numeric_grad(gamma, R, fwd)), 1e-7, 1e-5);
    GENUDC_CHECK_CLOSE(gbe, plus(numeric_grad(beta, R, fwd)), 1e-7, 1e-5);
  }
}
