// The bf16 GEMM (vdpbf16ps) against the reference over the fp32 GEMM test's edges: row and column
// tails below / at / above the 12 x 32 tile, odd K (a half pair), K = 0, all four transposes, strided
// leading dimensions, beta 0 over NaN and beta != 0. Each C is checked twice (as the conv3d bf16 test):
// exact, against the double reference on the bf16-rounded operands (fp32 accumulation error only), and
// accurate, within |alpha| sum |a| |b| x 2u of the double reference on the fp32 operands. Also: the same
// bits on 1 and 2 threads, the dispatch by Precision (gemm, the pointwise conv3d, linear and matmul
// with their backward passes under PrecisionScope). Skipped where the CPU has no AVX512-BF16.
#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <iterator>
#include <vector>

#include "tensor/cpu.h"
#include "tensor/kernels/conv3d.h"
#include "tensor/kernels/conv3d_pointwise.h"
#include "tensor/kernels/gemm_bf16_plan.h"
#include "tensor/kernels/gemm.h"
#include "tensor/ops.h"
#include "tensor/precision.h"
#include "bf16_test_util.h"
#include "test_kernels_util.h"

using namespace genudc;
using namespace genudc::testing;

namespace {

constexpr float kAlpha = 1.5f;

struct GemmCase {
  bool ta, tb;
  int64_t M, N, K, lda, ldb, ldc;
  float beta;
  std::vector<float> A, B, C0;
};

// `strided`: rows of A, B and C padded by 3, 2 and 5 elements (else dense).
GemmCase make_case(bool ta, bool tb, int64_t M, int64_t N, int64_t K, float beta, bool strided, Rng& rng) {
  GemmCase c{ta, tb, M, N, K, (ta ? M : K) + (strided ? 3 : 0), (tb ? K : N) + (strided ? 2 : 0), N + (strided ? 5 : 0),
             beta, {}, {}, {}};
  c.A = random_vec<float>(size_t((ta ? K : M) * c.lda), rng);
  c.B = random_vec<float>(size_t((tb ? N : K) * c.ldb), rng);
  c.C0 = random_vec<float>(size_t(M * c.ldc), rng);
  if (beta == 0.f)
    for (auto& e : c.C0) e = NAN;
  return c;
}

// The double reference of C on operands a, b (alpha, beta as given), C starting from c0.
std::vector<double> ref_c(const GemmCase& c, const std::vector<double>& a, const std::vector<double>& b, double alpha,
                          double beta, const std::vector<double>& c0) {
  std::vector<double> C = c0;
  gemm_ref<double>(c.ta, c.tb, c.M, c.N, c.K, alpha, a.data(), c.lda, b.data(), c.ldb, beta, C.data(), c.ldc);
  return C;
}

void check_gemm_bf16(const GemmCase& c) {
  INFO("M" << c.M << " N" << c.N << " K" << c.K << " ta" << c.ta << " tb" << c.tb << " beta " << c.beta);
  std::vector<float> C = c.C0;
  REQUIRE(gemm_bf16(c.ta, c.tb, c.M, c.N, c.K, kAlpha, c.A.data(), c.lda, c.B.data(), c.ldb, c.beta, C.data(), c.ldc));
  // C's rows are padded past N: those columns must be left exactly as they were, then leave the checks
  bool padding_kept = true;
  std::vector<double> c0 = as_double(c.C0);
  std::vector<float> before = c.C0;
  for (int64_t i = 0; i < c.M; ++i)
    for (int64_t j = 0; j < c.ldc; ++j) {
      const size_t e = size_t(i * c.ldc + j);
      if (j >= c.N) {
        padding_kept = padding_kept && (std::isnan(c.C0[e]) ? std::isnan(C[e]) : C[e] == c.C0[e]);
        C[e] = 0.f;
      }
      if (j >= c.N || c.beta == 0.f) c0[e] = 0.0, before[e] = 0.f;  // beta = 0 never reads C
    }
  CHECK(padding_kept);
  const std::vector<double> exact = ref_c(c, rounded(c.A), rounded(c.B), kAlpha, c.beta, c0);
  GENUDC_CHECK_CLOSE(C, exact, 2e-5 * std::sqrt(double(c.K + 1)), 1e-5);
  const std::vector<double> want = ref_c(c, as_double(c.A), as_double(c.B), kAlpha, c.beta, c0);
  const std::vector<double> sum_abs = ref_c(c, magnitudes(c.A), magnitudes(c.B), kAlpha, 0.0, std::vector<double>(c0.size(), 0.0));
  check_bf16_bound(C, want, sum_abs, before);
}

Tensor leaf(const Shape& shape, Rng& rng) {
  Tensor t = Tensor::from_vector(shape, random_vec<float>(size_t(shape.numel()), rng));
  t.set_requires_grad(true);
  return t;
}

}  // namespace

TEST_CASE("kernels gemm bf16: matches the reference over tails, odd K, transposes, strides, beta", "[kernels][bf16]") {
  if (!bf16_here()) return;
  Rng rng(31);
  struct Dims { int64_t M, N, K; };
  for (const Dims d : {Dims{1, 1, 1}, Dims{5, 7, 3}, Dims{12, 32, 16}, Dims{13, 33, 17}, Dims{25, 70, 64},
                       Dims{6, 16, 0}, Dims{37, 15, 129}, Dims{11, 31, 2}})
    for (int ta = 0; ta < 2; ++ta)
      for (int tb = 0; tb < 2; ++tb)
        for (float beta : {0.f, 0.5f}) check_gemm_bf16(make_case(ta, tb, d.M, d.N, d.K, beta, true, rng));
  check_gemm_bf16(make_case(false, false, 40, 96, 48, 0.f, false, rng));  // dense: full panels read in place
}

TEST_CASE("kernels gemm bf16: same bits on 1 and 2 threads; gemm dispatches by Precision", "[kernels][bf16]") {
  if (!bf16_here()) return;
  Rng rng(32);
  const GemmCase c = make_case(false, true, 150, 200, 300, 0.f, false, rng);
  auto run = [&](int threads, Precision prec) {
    const int saved = num_threads();
    set_num_threads(threads);
    std::vector<float> C(c.C0.size());
    gemm(c.ta, c.tb, c.M, c.N, c.K, kAlpha, c.A.data(), c.lda, c.B.data(), c.ldb, 0.f, C.data(), c.ldc, prec);
    set_num_threads(saved);
    return C;
  };
  const std::vector<float> one = run(1, Precision::bf16);
  CHECK(one == run(2, Precision::bf16));
  std::vector<float> direct(c.C0.size());
  REQUIRE(gemm_bf16(c.ta, c.tb, c.M, c.N, c.K, kAlpha, c.A.data(), c.lda, c.B.data(), c.ldb, 0.f, direct.data(), c.ldc));
  CHECK(one == direct);
  CHECK(one != run(1, Precision::fp32));
}

// Where the dispatch rule takes bf16 GEMMs for all three passes (conv3d_fast.cpp: grids of 8^3 .. 32^3
// voxels, at least 128 x 64 channel pairs; odd channels and extents for the tails).
TEST_CASE("kernels conv3d bf16: the pointwise shape runs as bf16 GEMMs, all three passes", "[kernels][bf16]") {
  if (!bf16_here()) return;
  Rng rng(33);
  const Conv3dShape s{2, 131, 67, 7, 8, 10, 1, 1, 0};
  const size_t S = 560, nx = s.N * s.Cin * S, nw = size_t(s.Cout) * s.Cin, ny = s.N * s.Cout * S;
  const auto x = random_vec<float>(nx, rng), w = random_vec<float>(nw, rng);
  const auto gy = random_vec<float>(ny, rng);
  std::vector<float> y(ny), gx(nx, 0.f), gw(nw, 0.f);
  conv3d_fwd(s, x.data(), w.data(), nullptr, y.data(), Precision::bf16);
  conv3d_bwd_data(s, gy.data(), w.data(), gx.data(), Precision::bf16);
  conv3d_bwd_weights(s, x.data(), gy.data(), gw.data(), nullptr, Precision::bf16);
  // exact: the double reference on the rounded operands
  std::vector<double> y_ref(ny), gx_ref(nx, 0.0), gw_ref(nw, 0.0);
  const auto xr = rounded(x), wr = rounded(w), gyr = rounded(gy);
  conv3d_fwd_ref<double>(s, xr.data(), wr.data(), nullptr, y_ref.data());
  conv3d_bwd_data_ref<double>(s, gyr.data(), wr.data(), gx_ref.data());
  conv3d_bwd_weights_ref<double>(s, xr.data(), gyr.data(), gw_ref.data(), nullptr);
  GENUDC_CHECK_CLOSE(y, y_ref, 1e-4, 1e-5);
  GENUDC_CHECK_CLOSE(gx, gx_ref, 1e-4, 1e-5);
  GENUDC_CHECK_CLOSE(gw, gw_ref, 1e-4, 1e-5);
  std::vector<float> y32(ny);
  conv3d_fwd(s, x.data(), w.data(), nullptr, y32.data(), Precision::fp32);
  CHECK(y != y32);  // the bf16 GEMM ran
}

// The pointwise bf16 passes (conv3d_pointwise_bf16.cpp: one region a call, B packed per task, wgrad in
// phases of items) give the bits of one gemm_bf16 per batch item, on 1 and 2 threads: voxel chunks with
// a tail panel, channels off the 32-column panels and 12-row tiles, odd voxel counts (a half pair),
// bias, backward-data accumulating and overwriting, and a backward-weights of several phases (2100
// voxels x 67 outputs: a phase is one item).
TEST_CASE("kernels conv3d bf16: the pointwise passes give the bits of a bf16 GEMM per batch item", "[kernels][bf16]") {
  if (!bf16_here()) return;
  Rng rng(36);
  for (const Conv3dShape s : {Conv3dShape{3, 45, 67, 7, 10, 30, 1, 1, 0}, Conv3dShape{2, 70, 19, 3, 5, 7, 1, 1, 0},
                              Conv3dShape{4, 16, 40, 4, 4, 4, 1, 1, 0}}) {
    INFO("Cin " << s.Cin << " Cout " << s.Cout);
    const int64_t S = int64_t(s.D) * s.H * s.W;
    const size_t nx = size_t(s.N * s.Cin * S), ny = size_t(s.N * s.Cout * S);
    const auto x = random_vec<float>(nx, rng), w = random_vec<float>(size_t(s.Cout) * s.Cin, rng);
    const auto b = random_vec<float>(size_t(s.Cout), rng), gy = random_vec<float>(ny, rng);
    const auto gx0 = random_vec<float>(nx, rng), gw0 = random_vec<float>(w.size(), rng);
    std::vector<float> y_ref(ny), gx_ref = gx0, gxo_ref(nx), gw_ref = gw0;
    for (int64_t n = 0; n < s.N; ++n) {
      float* yn = y_ref.data() + n * s.Cout * S;
      for (int o = 0; o < s.Cout; ++o) std::fill(yn + o * S, yn + (o + 1) * S, b[size_t(o)]);
      REQUIRE(gemm_bf16(false, false, s.Cout, S, s.Cin, 1.f, w.data(), s.Cin, x.data() + n * s.Cin * S, S, 1.f, yn, S));
      for (float* gxr : {gx_ref.data(), gxo_ref.data()})
        REQUIRE(gemm_bf16(true, false, s.Cin, S, s.Cout, 1.f, w.data(), s.Cin, gy.data() + n * s.Cout * S, S,
                          gxr == gx_ref.data() ? 1.f : 0.f, gxr + n * s.Cin * S, S));
      REQUIRE(gemm_bf16(false, true, s.Cout, s.Cin, S, 1.f, gy.data() + n * s.Cout * S, S, x.data() + n * s.Cin * S, S,
                        1.f, gw_ref.data(), s.Cin));
    }
    for (int threads : {1, 2}) {
      INFO("threads " << threads);
      const int saved = num_threads();
      set_num_threads(threads);
      std::vector<float> y(ny, NAN), gx = gx0, gxo(nx, NAN), gw = gw0;
      conv3d_detail::pointwise_fwd_bf16(s, x.data(), w.data(), b.data(), y.data());
      conv3d_detail::pointwise_bwd_data_bf16(s, gy.data(), w.data(), gx.data(), false);
      conv3d_detail::pointwise_bwd_data_bf16(s, gy.data(), w.data(), gxo.data(), true);
      conv3d_detail::pointwise_bwd_weights_bf16(s, x.data(), gy.data(), gw.data());
      set_num_threads(saved);
      CHECK(y == y_ref);
      CHECK(gx == gx_ref);
      CHECK(gxo == gxo_ref);
      CHECK(gw == gw_ref);
    }
  }
}

// The AVX-512 B pack of the pointwise chunks: bf16_pair's bits on any input bits (NaN, infinities, the
// largest finite, denormals, ties), a partial last panel, odd K (no partner row), zeros past N.
TEST_CASE("kernels gemm bf16: the AVX-512 B pack equals the scalar pairs on any bits", "[kernels][bf16]") {
  if (!bf16_here()) return;
  Rng rng(37);
  const int64_t N = 45, K = 7, K2 = 4, ldb = 50, NR = gemm_detail::kBf16Panel, panels = 2;
  std::vector<uint32_t> bits(size_t(K * ldb));
  for (auto& u : bits) u = uint32_t(rng.uniform_double() * 4294967295.0);
  const uint32_t specials[] = {0x7F800000, 0xFF800000, 0x7F800001, 0x7FFFFFFF, 0x00000001, 0x80008000, 0x7F7FFFFF, 0x3F808000};
  for (size_t i = 0; i < std::size(specials); ++i) bits[37 * i] = specials[i];
  std::vector<float> b(bits.size());
  std::memcpy(b.data(), bits.data(), 4 * bits.size());
  std::vector<uint32_t> bp(size_t(panels * K2 * NR), 0xdeadbeefu);
  gemm_detail::pack_b_avx512bf16(N, K, b.data(), ldb, K2, bp.data());
  size_t mismatches = 0;
  for (int64_t jp = 0; jp < panels; ++jp)
    for (int64_t kk = 0; kk < K2; ++kk)
      for (int64_t jj = 0; jj < NR; ++jj) {
        const int64_t j = jp * NR + jj, k = 2 * kk;
        const uint32_t want = j < N ? bf16_pair(b[size_t(k * ldb + j)], k + 1 < K ? b[size_t((k + 1) * ldb + j)] : 0.f) : 0u;
        mismatches += bp[size_t((jp * K2 + kk) * NR + jj)] != want;
      }
  CHECK(mismatches == 0);
}

// Where the rule keeps fp32 under Precision::bf16: the same bits as Precision::fp32, pass by pass.
TEST_CASE("kernels conv3d bf16: the pointwise shape keeps fp32 on small grids and few channels", "[kernels][bf16]") {
  if (!bf16_here()) return;
  Rng rng(35);
  struct Case {
    Conv3dShape s;
    bool wgrad_fp32;
  };
  for (const Case& c : {Case{{2, 19, 21, 3, 4, 5, 1, 1, 0}, true},    // below 8^3: the NCDHW product kernels
                        Case{{2, 40, 24, 8, 8, 9, 1, 1, 0}, false},  // 8^3, 40 x 24 pairs: fp32 GEMMs, bf16 wgrad
                        Case{{1, 75, 66, 31, 33, 33, 1, 1, 0}, true}}) {  // 32^3, 4950 pairs: the fp32 blocked wgrad
    const Conv3dShape& s = c.s;
    const size_t S = size_t(s.D) * s.H * s.W, nx = s.N * s.Cin * S, nw = size_t(s.Cout) * s.Cin, ny = s.N * s.Cout * S;
    const auto x = random_vec<float>(nx, rng), w = random_vec<float>(nw, rng), gy = random_vec<float>(ny, rng);
    std::vector<float> y[2], gx[2], gw[2];
    for (int i = 0; i < 2; ++i) {
      const Precision prec = i ? Precision::bf16 : Precision::fp32;
      y[i].resize(ny), gx[i].assign(nx, 0.f), gw[i].assign(nw, 0.f);
      conv3d_fwd(s, x.data(), w.data(), nullptr, y[i].data(), prec);
      conv3d_bwd_data(s, gy.data(), w.data(), gx[i].data(), prec);
      conv3d_bwd_weights(s, x.data(), gy.data(), gw[i].data(), nullptr, prec);
    }
    CHECK(y[1] == y[0]);
    CHECK(gx[1] == gx[0]);
    CHECK((gw[1] == gw[0]) == c.wgrad_fp32);
  }
}

// The backward-data on fewer than 8^3 columns in all keeps fp32 (the 4^3 latent at batch 1), the forward
// and backward-weights run bf16 (at least 128 x 64 pairs).
TEST_CASE("kernels conv3d bf16: the pointwise forward and backward-data keep fp32 on few columns", "[kernels][bf16]") {
  if (!bf16_here()) return;
  Rng rng(36);
  const Conv3dShape s{1, 130, 66, 3, 4, 5, 1, 1, 0};
  const size_t S = 60, nx = s.Cin * S, nw = size_t(s.Cout) * s.Cin, ny = s.Cout * S;
  const auto x = random_vec<float>(nx, rng), w = random_vec<float>(nw, rng), gy = random_vec<float>(ny, rng);
  std::vector<float> y[2], gx[2], gxo[2], gw[2];
  for (int i = 0; i < 2; ++i) {
    const Precision prec = i ? Precision::bf16 : Precision::fp32;
    y[i].resize(ny), gx[i].assign(nx, 0.5f), gxo[i].assign(nx, 7.f), gw[i].assign(nw, 0.f);
    conv3d_fwd(s, x.data(), w.data(), nullptr, y[i].data(), prec);
    conv3d_bwd_data(s, gy.data(), w.data(), gx[i].data(), prec);
    conv3d_bwd_data_overwrite(s, gy.data(), w.data(), gxo[i].data(), prec);
    conv3d_bwd_weights(s, x.data(), gy.data(), gw[i].data(), nullptr, prec);
  }
  CHECK(y[1] == y[0]);
  CHECK(gx[1] == gx[0]);
  CHECK(gxo[1] == gxo[0]);
  CHECK(gw[1] != gw[0]);  // the backward-weights stays bf16
}

TEST_CASE("ops linear and matmul under PrecisionScope(bf16): bf16 forward and backward, fp32 after", "[kernels][bf16]") {
  if (!bf16_here()) return;
  Rng rng(34);
  const Tensor x = leaf({6, 37}, rng);
  const Tensor w = leaf({45, 37}, rng);
  Tensor y;
  {
    const PrecisionScope bf16(Precision::bf16);
    CHECK(compute_precision() == Precision::bf16);
    y = linear(x, w, Tensor());
  }
  CHECK(compute_precision() == Precision::fp32);
  sum(y).backward();  // outside the scope: the backward keeps the forward's precision
  // y = x W^T and dW = 1^T x: rounded operands in double
  const auto xr = rounded(x.to_vector()), wr = rounded(w.to_vector());
  std::vector<double> y_ref(6 * 45), ones(6 * 45, 1.0), gw_ref(45 * 37), gx_ref(6 * 37);
  gemm_ref<double>(false, true, 6, 45, 37, 1.0, xr.data(), 37, wr.data(), 37, 0.0, y_ref.data(), 45);
  gemm_ref<double>(true, false, 45, 37, 6, 1.0, ones.data(), 45, xr.data(), 37, 0.0, gw_ref.data(), 37);
  gemm_ref<double>(false, false, 6, 37, 45, 1.0, ones.data(), 45, wr.data(), 37, 0.0, gx_ref.data(), 37);
  GENUDC_CHECK_CLOSE(y.to_vector(), y_ref, 1e-5, 1e-5);
  GENUDC_CHECK_CLOSE(w.grad().to_vector(), gw_ref, 1e-5, 1e-5);
  GENUDC_CHECK_CLOSE(x.grad().to_vector(), gx_ref, 1e-5, 1e-5);
  // matmul: bf16 inside the scope, the fp32 GEMM outside
  const Tensor a = Tensor::from_vector({2, 5, 33}, random_vec<float>(2 * 5 * 33, rng));
  const Tensor b = Tensor::from_vector({33, 17}, random_vec<float>(33 * 17, rng));
  std::vector<float> m16;
  {
    const PrecisionScope bf16(Precision::bf16);
    m16 = matmul(a, b).to_vector();
  }
  std::vector<double> m_ref(2 * 5 * 17);
  const auto ar = rounded(a.to_vector()), br = rounded(b.to_vector());
  gemm_ref<double>(false, false, 10, 17, 33, 1.0, ar.data(), 33, br.data(), 17, 0.0, m_ref.data(), 17);
  GENUDC_CHECK_CLOSE(m16, m_ref, 1e-5, 1e-5);
  CHECK(matmul(a, b).to_vector() != m16);
}
