// The bf16 fused attention (vdpbf16ps) against the reference, over the fp32 attention test's edges
// (token counts below, at and above the 64- and 96-token blocks, T = 150 a tie run in 96s, channels
// below / above the vector width and odd, B > 1, outputs pre-filled with NaN, gradients accumulated
// onto random values). Each output is checked twice:
//   exact:    against the double reference on the bf16-rounded q, k, v, go, element by element within
//             what the kernel rounds on top: P and dS to bf16 before their products (u relative per
//             term: u sum_j P_ij |v_j| for o, u sum_i P_ij |go_i| for dV, u sum |dS| |q| or |k| for dK,
//             dQ) and delta = go . o from the fp32 go (u sum_c |go_c o_c| per dS / P), plus fp32 noise;
//             this pins the pair layouts and the padding;
//   accuracy: against the double reference on the fp32 operands, within 16u of the output's largest
//             magnitude (normwise: the error passes through the softmax, no elementwise product bound).
// Skipped where the CPU has no AVX512-BF16.
#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <vector>

#include "tensor/cpu.h"
#include "tensor/kernels/attention.h"
#include "bf16_test_util.h"
#include "test_kernels_util.h"

using namespace genudc;
using namespace genudc::testing;

namespace {

const double kU = std::ldexp(1.0, -8);

// P (T, T) and scale * dS (T, T) of batch b, in double, as attention_bwd_ref defines them.
struct Probs {
  std::vector<double> P, dS;
};
Probs probs(const AttentionShape& s, int b, const std::vector<double>& q, const std::vector<double>& k,
            const std::vector<double>& v, const std::vector<double>& go, const std::vector<double>& o) {
  const int T = s.T, Dh = s.Dh;
  const int64_t base = int64_t(b) * Dh * T;
  auto at = [&](const std::vector<double>& t, int d, int j) { return t[size_t(base + int64_t(d) * T + j)]; };
  Probs r{std::vector<double>(size_t(T) * T), std::vector<double>(size_t(T) * T)};
  for (int i = 0; i < T; ++i) {
    double mx = -INFINITY, sum = 0, delta = 0;
    for (int d = 0; d < Dh; ++d) delta += at(go, d, i) * at(o, d, i);
    for (int j = 0; j < T; ++j) {
      double dot = 0;
      for (int d = 0; d < Dh; ++d) dot += at(q, d, i) * at(k, d, j);
      r.P[size_t(i) * T + j] = s.scale * dot;
      mx = std::max(mx, s.scale * dot);
    }
    for (int j = 0; j < T; ++j) sum += (r.P[size_t(i) * T + j] = std::exp(r.P[size_t(i) * T + j] - mx));
    for (int j = 0; j < T; ++j) {
      double dp = 0;
      for (int d = 0; d < Dh; ++d) dp += at(go, d, i) * at(v, d, j);
      double& p = r.P[size_t(i) * T + j];
      p /= sum;
      r.dS[size_t(i) * T + j] = s.scale * p * (dp - delta);
    }
  }
  return r;
}

// Within bound[e] of want[e] for every element (bounds already include the slack).
void check_within(const std::vector<float>& got, const std::vector<double>& want, const std::vector<double>& bound,
                  const char* what) {
  Worst w;
  for (size_t i = 0; i < got.size(); ++i) {
    const double r = std::isfinite(got[i]) ? std::abs(got[i] - want[i]) / bound[i] : INFINITY;
    if (!(r <= w.ratio)) w = {r, i, double(got[i]), want[i]};
  }
  INFO(what << ": " << w.str());
  CHECK(w.ok());
}

// |got - want| <= 16u max |want| + 1e-5 for every element.
void check_normwise(const std::vector<float>& got, const std::vector<double>& want, const char* what) {
  double mx = 0;
  for (double x : want) mx = std::max(mx, std::abs(x));
  check_within(got, want, std::vector<double>(got.size(), 16 * kU * mx + 1e-5), what);
}

void check_attention_bf16(const AttentionShape& s, Rng& rng) {
  INFO("B" << s.B << " Dh" << s.Dh << " T" << s.T << " scale " << s.scale);
  const size_t n = size_t(s.B) * s.Dh * s.T, nt = size_t(s.B) * s.T;
  const int T = s.T, Dh = s.Dh;
  const auto q = random_vec<float>(n, rng), k = random_vec<float>(n, rng), v = random_vec<float>(n, rng);
  const auto go = random_vec<float>(n, rng);
  const auto qr = rounded(q), kr = rounded(k), vr = rounded(v), gor = rounded(go);
  std::vector<double> o_r(n), lse_r(nt), o_d(n), lse_d(nt);
  attention_fwd_ref<double>(s, qr.data(), kr.data(), vr.data(), o_r.data(), lse_r.data());
  attention_fwd_ref<double>(s, as_double(q).data(), as_double(k).data(), as_double(v).data(), o_d.data(), lse_d.data());

  std::vector<float> o(n, NAN), lse(nt, NAN);
  REQUIRE(attention_fwd_bf16(s, q.data(), k.data(), v.data(), o.data(), lse.data()));
  const std::vector<float> o_f(o_r.begin(), o_r.end()), lse_f(lse_r.begin(), lse_r.end());
  const auto g0 = random_vec<float>(n, rng);
  auto gq = g0, gk = g0, gv = g0;
  REQUIRE(attention_bwd_bf16(s, q.data(), k.data(), v.data(), o_f.data(), lse_f.data(), go.data(), gq.data(), gk.data(),
                             gv.data()));

  // exact: the reference on the rounded operands (the backward from the same o and lse as the kernel)
  std::vector<double> gq_r = as_double(g0), gk_r = gq_r, gv_r = gq_r;
  const std::vector<double> o_fd = as_double(o_f), lse_fd = as_double(lse_f);
  attention_bwd_ref<double>(s, qr.data(), kr.data(), vr.data(), o_fd.data(), lse_fd.data(), gor.data(), gq_r.data(),
                            gk_r.data(), gv_r.data());
  std::vector<double> bo(n), bq(n), bk(n), bv(n);
  for (int b = 0; b < s.B; ++b) {
    const Probs pr = probs(s, b, qr, kr, vr, gor, o_fd);
    const int64_t base = int64_t(b) * Dh * T;
    auto e = [&](int d, int j) { return size_t(base + int64_t(d) * T + j); };
    std::vector<double> dgo(size_t(T), 0.0);  // the delta term: sum_c |go_c o_c| u, per query
    for (int i = 0; i < T; ++i)
      for (int d = 0; d < Dh; ++d) dgo[size_t(i)] += kU * std::abs(double(go[e(d, i)]) * o_fd[e(d, i)]);
    for (int d = 0; d < Dh; ++d)
      for (int j = 0; j < T; ++j) {
        double so = 0, sv = 0, sk = 0, sq = 0;
        for (int i = 0; i < T; ++i) {
          const double pij = pr.P[size_t(i) * T + j], pji = pr.P[size_t(j) * T + i];
          const double dsij = std::abs(pr.dS[size_t(i) * T + j]) * kU + s.scale * pij * dgo[size_t(i)];
          const double dsji = std::abs(pr.dS[size_t(j) * T + i]) * kU + s.scale * pji * dgo[size_t(j)];
          so += pji * std::abs(vr[e(d, i)]);   // o[d, j]: sum over keys i
          sv += pij * std::abs(gor[e(d, i)]);  // dV[d, j]: sum over queries i
          sk += dsij * std::abs(qr[e(d, i)]);  // dK[d, j]
          sq += dsji * std::abs(kr[e(d, i)]);  // dQ[d, j]: sum over keys i
        }
        const size_t x = e(d, j);
        bo[x] = 1.01 * kU * so + 1e-5 * (1 + std::abs(o_r[x]));
        bv[x] = 1.01 * kU * sv + 1e-5 * (1 + std::abs(gv_r[x]));
        bk[x] = 1.01 * sk + 1e-5 * (1 + std::abs(gk_r[x]));
        bq[x] = 1.01 * sq + 1e-5 * (1 + std::abs(gq_r[x]));
      }
  }
  check_within(o, o_r, bo, "o, exact");
  GENUDC_CHECK_CLOSE(lse, lse_r, 1e-5, 1e-5);
  check_within(gv, gv_r, bv, "dV, exact");
  check_within(gk, gk_r, bk, "dK, exact");
  check_within(gq, gq_r, bq, "dQ, exact");

  // accuracy: against the fp32 operands (backward from the double o and lse)
  check_normwise(o, o_d, "o, accuracy");
  const std::vector<float> od_f(o_d.begin(), o_d.end()), lsed_f(lse_d.begin(), lse_d.end());
  std::vector<float> hq(n, 0.f), hk(n, 0.f), hv(n, 0.f);
  REQUIRE(attention_bwd_bf16(s, q.data(), k.data(), v.data(), od_f.data(), lsed_f.data(), go.data(), hq.data(), hk.data(),
                             hv.data()));
  std::vector<double> gq_d(n, 0.0), gk_d(n, 0.0), gv_d(n, 0.0);
  const std::vector<double> od_fd = as_double(od_f), lsed_fd = as_double(lsed_f);
  attention_bwd_ref<double>(s, as_double(q).data(), as_double(k).data(), as_double(v).data(), od_fd.data(),
                            lsed_fd.data(), as_double(go).data(), gq_d.data(), gk_d.data(), gv_d.data());
  check_normwise(hq, gq_d, "dQ, accuracy");
  check_normwise(hk, gk_d, "dK, accuracy");
  check_normwise(hv, gv_d, "dV, accuracy");
}

}  // namespace

TEST_CASE("kernels attention bf16: matches the reference (blocks, tails, odd channels, B > 1)", "[kernels][bf16]") {
  if (!bf16_here()) return;
  Rng rng(51);
  for (const AttentionShape s : {AttentionShape{1, 4, 7, 0.5f}, AttentionShape{2, 16, 96, 0.25f},
                                 AttentionShape{2, 19, 200, 0.23f}, AttentionShape{1, 33, 97, 0.17f},
                                 AttentionShape{1, 8, 64, 3.0f}, AttentionShape{1, 32, 150, 0.2f}})
    check_attention_bf16(s, rng);
}

// The forward's tasks own their outputs (the same bits on any thread count); the backward sums per-thread
// dQ copies in thread order (the same bits for the same thread count), as the fp32 kernels do.
TEST_CASE("kernels attention bf16: dispatched by Precision, reproducible bits", "[kernels][bf16]") {
  if (!bf16_here()) return;
  Rng rng(52);
  const AttentionShape s{2, 32, 250, 0.25f};
  REQUIRE(attention_bf16_preferred(s));
  const size_t n = size_t(s.B) * s.Dh * s.T, nt = size_t(s.B) * s.T;
  const auto q = random_vec<float>(n, rng), k = random_vec<float>(n, rng), v = random_vec<float>(n, rng);
  const auto go = random_vec<float>(n, rng);
  auto run = [&](int threads, Precision prec) {
    const int saved = num_threads();
    set_num_threads(threads);
    std::vector<float> o(n), lse(nt), g(3 * n, 0.f);
    attention_fwd(s, q.data(), k.data(), v.data(), o.data(), lse.data(), prec);
    attention_bwd(s, q.data(), k.data(), v.data(), o.data(), lse.data(), go.data(), g.data(), g.data() + n,
                  g.data() + 2 * n, prec);
    set_num_threads(saved);
    o.insert(o.end(), g.begin(), g.end());
    return o;
  };
  const std::vector<float> one = run(1, Precision::bf16), two = run(2, Precision::bf16);
  CHECK(std::equal(one.begin(), one.begin() + long(n), two.begin()));
  CHECK(two == run(2, Precision::bf16));
  std::vector<float> o(n), lse(nt);
  REQUIRE(attention_fwd_bf16(s, q.data(), k.data(), v.data(), o.data(), lse.data()));
  CHECK(std::vector<float>(one.begin(), one.begin() + long(n)) == o);  // the bf16 kernel ran
  CHECK(one != run(1, Precision::fp32));
}

// Where attention_bf16_preferred keeps fp32 (up to kAttnSmallBlock tokens, 16 channels a head), Precision::bf16
// gives the fp32 bits.
TEST_CASE("kernels attention bf16: small shapes keep fp32 under Precision::bf16", "[kernels][bf16]") {
  if (!bf16_here()) return;
  Rng rng(53);
  for (const AttentionShape& s : {AttentionShape{3, 32, 64, 0.2f}, AttentionShape{2, 16, 130, 0.25f}}) {
    CHECK_FALSE(attention_bf16_preferred(s));
    const size_t n = size_t(s.B) * s.Dh * s.T, nt = size_t(s.B) * s.T;
    const auto q = random_vec<float>(n, rng), k = random_vec<float>(n, rng), v = random_vec<float>(n, rng);
    const auto go = random_vec<float>(n, rng);
    auto run = [&](Precision prec) {
      std::vector<float> o(n), lse(nt), g(3 * n, 0.f);
      attention_fwd(s, q.data(), k.data(), v.data(), o.data(), lse.data(), prec);
      attention_bwd(s, q.data(), k.data(), v.data(), o.data(), lse.data(), go.data(), g.data(), g.data() + n,
                    g.data() + 2 * n, prec);
      o.insert(o.end(), g.begin(), g.end());
      return o;
    };
    CHECK(run(Precision::bf16) == run(Precision::fp32));
  }
  CHECK(attention_bf16_preferred(AttentionShape{1, 32, 65, 0.2f}));
}

// A NaN in one key reaches every query's outputs in both precisions (the bf16 exp clamps its argument
// from below: the clamp must not turn a NaN score into a zero weight while the row's max stays finite).
TEST_CASE("kernels attention: a NaN key gives NaN outputs, fp32 and bf16", "[kernels][bf16]") {
  Rng rng(54);
  const AttentionShape s{1, 32, 200, 0.2f};
  const size_t n = size_t(s.Dh) * s.T;
  const auto q = random_vec<float>(n, rng), v = random_vec<float>(n, rng);
  auto k = random_vec<float>(n, rng);
  k[size_t(5) * s.T + 77] = NAN;  // key 77's channel 5: k is (B, Dh, T)
  for (const Precision prec : {Precision::fp32, Precision::bf16}) {
    if (prec == Precision::bf16 && !bf16_here()) continue;
    INFO((prec == Precision::bf16 ? "bf16" : "fp32"));
    std::vector<float> o(n), lse(size_t(s.T));
    attention_fwd(s, q.data(), k.data(), v.data(), o.data(), lse.data(), prec);
    CHECK(std::all_of(o.begin(), o.end(), [](float x) { return std::isnan(x); }));
  }
}
