// Element-wise ops: forward values from direct formulas, gradient checks (double reference kernels),
// float wiring and accumulation (tests/gradcheck.h), broadcasting cases, views, errors.
#include <catch2/catch.hpp>
#include <cmath>
#include <limits>

#include "gradcheck.h"
#include "tensor/ops.h"
#include "tensor/ops/elementwise_ref.h"

using namespace genudc;
using gc::DVec;

namespace {

Tensor arange(const Shape& s, float start = 0.0f, float step = 1.0f) {
  std::vector<float> v(size_t(s.numel()));
  for (size_t i = 0; i < v.size(); ++i) v[i] = start + step * float(i);
  return Tensor::from_vector(s, v);
}

// numpy broadcast shape, written out directly for the tests
Shape broadcast_shape(const Shape& a, const Shape& b) {
  const int r = std::max(a.rank, b.rank);
  std::vector<int64_t> d(static_cast<size_t>(r));
  for (int i = 0; i < r; ++i) {
    const int ia = i - (r - a.rank), ib = i - (r - b.rank);
    const int64_t ea = ia >= 0 ? a[ia] : 1, eb = ib >= 0 ? b[ib] : 1;
    d[size_t(i)] = std::max(ea, eb);
  }
  return Shape(d);
}

template <BinaryOp op>
gc::OpCase binary_case(const std::string& name, const Shape& a, const Shape& b,
                       Tensor (*fn)(const Tensor&, const Tensor&), double blo = -1, double bhi = 1) {
  const Shape out = broadcast_shape(a, b);
  gc::OpCase c;
  c.name = name + " " + a.str() + " " + b.str();
  c.inputs = {{a, -1, 1, true}, {b, blo, bhi, true}};
  c.out_shape = out;
  c.ref_fwd = [=](const std::vector<DVec>& in) {
    DVec y(size_t(out.numel()));
    binary_fwd_ref<op>(out, a, in[0].data(), b, in[1].data(), y.data());
    return y;
  };
  c.ref_bwd = [=](const std::vector<DVec>& in, const DVec& g, std::vector<DVec>& gin) {
    binary_bwd_ref<op>(out, a, in[0].data(), b, in[1].data(), g.data(), gin[0].data(), gin[1].data());
  };
  c.op = [fn](const std::vector<Tensor>& in) { return fn(in[0], in[1]); };
  return c;
}

template <UnaryOp op>
gc::OpCase unary_case(const std::string& name, Tensor (*fn)(const Tensor&), double lo, double hi) {
  const Shape s{2, 6, 3, 5, 6};
  gc::OpCase c;
  c.name = name;
  c.inputs = {{s, lo, hi, true}};
  c.out_shape = s;
  c.ref_fwd = [](const std::vector<DVec>& in) {
    DVec y(in[0].size());
    unary_fwd_ref<op>(int64_t(y.size()), in[0].data(), y.data());
    return y;
  };
  c.ref_bwd = [](const std::vector<DVec>& in, const DVec& g, std::vector<DVec>& gin) {
    unary_bwd_ref<op>(int64_t(g.size()), in[0].data(), g.data(), gin[0].data());
  };
  c.op = [fn](const std::vector<Tensor>& in) { return fn(in[0]); };
  return c;
}

// The broadcasting cases of the brief: same shape, per-channel bias, per-(N, C) time embedding,
// a missing leading dim, both operands broadcasting, a scalar.
const std::vector<std::pair<Shape, Shape>> kBroadcastCases = {
    {{2, 6, 3, 5, 6}, {2, 6, 3, 5, 6}}, {{2, 6, 3, 5, 6}, {1, 6, 1, 1, 1}}, {{2, 6, 5, 3, 5}, {2, 6, 1, 1, 1}},
    {{2, 6, 3, 5}, {5}},               {{2, 1, 3}, {1, 6, 1}},             {{6, 5}, {}},
    {{1, 6, 1, 1, 1}, {2, 6, 3, 5, 3}},
};

}  // namespace

TEST_CASE("add/sub/mul/div: forward values with broadcasting", "[ops][elementwise]") {
  // x (2, 3, 1, 1, 2) = 0..11; bias (1, 3, 1, 1, 1) = 10, 20, 30; temb (2, 3, 1, 1, 1) = 1..6
  const Tensor x = arange({2, 3, 1, 1, 2});
  const Tensor bias = Tensor::from_vector({1, 3, 1, 1, 1}, {10, 20, 30});
  const Tensor temb = arange({2, 3, 1, 1, 1}, 1.0f);
  const std::vector<float> xb = add(x, bias).to_vector();
  const std::vector<float> xt = mul(x, temb).to_vector();
  for (int n = 0; n < 2; ++n)
    for (int c = 0; c < 3; ++c)
      for (int w = 0; w < 2; ++w) {
        const int i = (n * 3 + c) * 2 + w;
        REQUIRE(xb[size_t(i)] == float(i + 10 * (c + 1)));
        REQUIRE(xt[size_t(i)] == float(i * (n * 3 + c + 1)));
      }
  REQUIRE(sub(x, bias).at({1, 2, 0, 0, 1}) == 11.0f - 30.0f);
  REQUIRE(div(x, bias).at({0, 1, 0, 0, 1}) == Approx(3.0f / 20.0f));
  // (2, 1) op (3): outer structure
  const Tensor col = Tensor::from_vector({2, 1}, {1, 2}), row = Tensor::from_vector({3}, {10, 20, 30});
  REQUIRE(add(col, row).shape() == Shape{2, 3});
  REQUIRE(add(col, row).to_vector() == std::vector<float>{11, 21, 31, 12, 22, 32});
  REQUIRE((col * 2.0f + 1.0f).to_vector() == std::vector<float>{3, 5});
  REQUIRE((-row).to_vector() == std::vector<float>{-10, -20, -30});
}

TEST_CASE("add/sub/mul/div: shape errors name both shapes", "[ops][elementwise]") {
  const Tensor a = Tensor::zeros({2, 6, 3}), b = Tensor::zeros({2, 5, 3});
  REQUIRE_THROWS_WITH(add(a, b), Catch::Contains("add") && Catch::Contains("(2, 6, 3)") && Catch::Contains("(2, 5, 3)"));
  REQUIRE_THROWS_WITH(mul(a, Tensor::zeros({4})), Catch::Contains("mul") && Catch::Contains("(4)"));
}

TEST_CASE("unary ops: forward values against direct formulas", "[ops][elementwise]") {
  const std::vector<float> xs = {-3.0f, -0.5f, 0.0f, 0.25f, 2.0f};
  const Tensor x = Tensor::from_vector({5}, xs);
  const Tensor xp = Tensor::from_vector({3}, {0.25f, 1.0f, 4.0f});
  REQUIRE(sqrt(xp).to_vector() == std::vector<float>{0.5f, 1.0f, 2.0f});
  REQUIRE(log(xp).at({1}) == 0.0f);
  REQUIRE(log(xp).at({2}) == Approx(2.0 * 0.6931471805599453));
  const std::vector<float> e = exp(x).to_vector(), s = sigmoid(x).to_vector(), t = tanh(x).to_vector(),
                           si = silu(x).to_vector();
  for (size_t i = 0; i < xs.size(); ++i) {
    const double v = xs[i];
    REQUIRE(e[i] == Approx(std::exp(v)).epsilon(1e-6));
    REQUIRE(s[i] == Approx(1.0 / (1.0 + std::exp(-v))).epsilon(1e-6));
    REQUIRE(t[i] == Approx((std::exp(2 * v) - 1) / (std::exp(2 * v) + 1)).epsilon(1e-6).margin(1e-7));
    REQUIRE(si[i] == Approx(v / (1.0 + std::exp(-v))).epsilon(1e-6).margin(1e-7));
  }
  REQUIRE(sigmoid(x).at({2}) == 0.5f);
  REQUIRE(clamp(x, -1.0f, 1.0f).to_vector() == std::vector<float>{-1.0f, -0.5f, 0.0f, 0.25f, 1.0f});
  REQUIRE(scale(x, -2.0f).to_vector() == std::vector<float>{6.0f, 1.0f, 0.0f, -0.5f, -4.0f});
  REQUIRE(add_scalar(x, 3.0f).to_vector() == std::vector<float>{0.0f, 2.5f, 3.0f, 3.25f, 5.0f});
  REQUIRE_THROWS_WITH(clamp(x, 1.0f, -1.0f), Catch::Contains("clamp"));
}

TEST_CASE("add: gradient check over broadcasting cases", "[ops][elementwise][grad]") {
  for (const auto& [a, b] : kBroadcastCases) REQUIRE_GRADCHECK(binary_case<BinaryOp::add>("add", a, b, &add));
}
TEST_CASE("sub: gradient check over broadcasting cases", "[ops][elementwise][grad]") {
  for (const auto& [a, b] : kBroadcastCases) REQUIRE_GRADCHECK(binary_case<BinaryOp::sub>("sub", a, b, &sub));
}
TEST_CASE("mul: gradient check over broadcasting cases", "[ops][elementwise][grad]") {
  for (const auto& [a, b] : kBroadcastCases) REQUIRE_GRADCHECK(binary_case<BinaryOp::mul>("mul", a, b, &mul));
}
TEST_CASE("div: gradient check over broadcasting cases", "[ops][elementwise][grad]") {
  // denominators in [0.5, 2]
  for (const auto& [a, b] : kBroadcastCases)
    REQUIRE_GRADCHECK(binary_case<BinaryOp::div>("div", a, b, &div, 0.5, 2.0));
}

TEST_CASE("unary ops: gradient checks", "[ops][elementwise][grad]") {
  REQUIRE_GRADCHECK(unary_case<UnaryOp::neg>("neg", &neg, -2, 2));
  REQUIRE_GRADCHECK(unary_case<UnaryOp::exp>("exp", &exp, -2, 2));
  REQUIRE_GRADCHECK(unary_case<UnaryOp::log>("log", &log, 0.2, 3));
  REQUIRE_GRADCHECK(unary_case<UnaryOp::sqrt>("sqrt", &sqrt, 0.2, 3));
  REQUIRE_GRADCHECK(unary_case<UnaryOp::sigmoid>("sigmoid", &sigmoid, -4, 4));
  REQUIRE_GRADCHECK(unary_case<UnaryOp::tanh>("tanh", &tanh, -3, 3));
  REQUIRE_GRADCHECK(unary_case<UnaryOp::silu>("silu", &silu, -4, 4));
}

TEST_CASE("scale, add_scalar, clamp: gradient checks", "[ops][elementwise][grad]") {
  const Shape s{2, 6, 5, 3, 3};
  auto scalar_case = [&](const std::string& name, std::function<double(double)> f, std::function<double(double)> df,
                         std::function<Tensor(const Tensor&)> op) {
    gc::OpCase c;
    c.name = name;
    c.inputs = {{s, -2, 2, true}};
    c.out_shape = s;
    c.ref_fwd = [f](const std::vector<DVec>& in) {
      DVec y(in[0].size());
      for (size_t i = 0; i < y.size(); ++i) y[i] = f(in[0][i]);
      return y;
    };
    c.ref_bwd = [df](const std::vector<DVec>& in, const DVec& g, std::vector<DVec>& gin) {
      for (size_t i = 0; i < g.size(); ++i) gin[0][i] += g[i] * df(in[0][i]);
    };
    c.op = [op](const std::vector<Tensor>& in) { return op(in[0]); };
    return c;
  };
  REQUIRE_GRADCHECK(scalar_case("scale", [](double x) { return -1.5 * x; }, [](double) { return -1.5; },
                                [](const Tensor& t) { return scale(t, -1.5f); }));
  REQUIRE_GRADCHECK(scalar_case("add_scalar", [](double x) { return x + 0.75; }, [](double) { return 1.0; },
                                [](const Tensor& t) { return add_scalar(t, 0.75f); }));
  REQUIRE_GRADCHECK(scalar_case(
      "clamp",
      [](double x) {
        double y;
        clamp_fwd_ref(1, &x, -0.7, 0.9, &y);
        return y;
      },
      [](double x) {
        double g = 0, one = 1;
        clamp_bwd_ref(1, &x, -0.7, 0.9, &one, &g);
        return g;
      },
      [](const Tensor& t) { return clamp(t, -0.7f, 0.9f); }));
}

TEST_CASE("element-wise ops accept strided views and keep the gradient path", "[ops][elementwise]") {
  // a (3, 4) transposed view (4, 3) + row (3): d/da of sum(w * (a^T + row)) = w^T
  Tensor a = arange({3, 4}).set_requires_grad();
  Tensor row = Tensor::from_vector({3}, {100, 200, 300}).set_requires_grad();
  Tensor at = permute(a, {1, 0});
  REQUIRE_FALSE(at.is_contiguous());
  Tensor y = add(at, row);
  REQUIRE(y.at({1, 2}) == 2 * 4 + 1 + 300.0f);
  const Tensor w = arange({4, 3}, 1.0f);
  y.backward(w);
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 4; ++j) REQUIRE(a.grad().at({i, j}) == w.at({j, i}));
  REQUIRE(row.grad().to_vector() == std::vector<float>{1 + 4 + 7 + 10, 2 + 5 + 8 + 11, 3 + 6 + 9 + 12});
}

TEST_CASE("element-wise ops: large inputs (parallel, coalesced path) match the reference", "[ops][elementwise]") {
  Rng rng(7);
  const Tensor x = Tensor::normal({2, 8, 16, 16, 16}, 0, 1, rng), b = Tensor::normal({1, 8, 1, 1, 1}, 0, 1, rng);
  const std::vector<float> y = mul(silu(x), b).to_vector();
  const std::vector<float> xv = x.to_vector(), bv = b.to_vector();
  std::vector<float> s(xv.size()), want(xv.size());
  unary_fwd_ref<UnaryOp::silu>(int64_t(xv.size()), xv.data(), s.data());
  binary_fwd_ref<BinaryOp::mul>(x.shape(), x.shape(), s.data(), b.shape(), bv.data(), want.data());
  // same formulas; vectorised and scalar code may differ in the last bit (contraction, libm)
  size_t bad = 0;
  for (size_t i = 0; i < y.size(); ++i) bad += !(std::abs(y[i] - want[i]) <= 1e-6f * (1.0f + std::abs(want[i])));
  REQUIRE(bad == 0);
}

TEST_CASE("element-wise ops: one long run (same shapes, a scalar operand) split over threads", "[ops][elementwise]") {
  Rng rng(8);
  // 3 * 97 * 21 * 17 = 103,887 elements: one coalesced dim above the parallel grain, a partial last chunk
  const Tensor a = Tensor::normal({3, 97, 21, 17}, 0, 1, rng), b = Tensor::normal({3, 97, 21, 17}, 0, 1, rng);
  const Tensor s = Tensor::normal({1}, 0, 1, rng);
  const std::vector<float> av = a.to_vector(), bv = b.to_vector(), sv = s.to_vector();
  std::vector<float> want_add(av.size()), want_mul(av.size());
  binary_fwd_ref<BinaryOp::add>(a.shape(), a.shape(), av.data(), b.shape(), bv.data(), want_add.data());
  binary_fwd_ref<BinaryOp::mul>(a.shape(), a.shape(), av.data(), s.shape(), sv.data(), want_mul.data());
  const int threads = num_threads();
  for (int t : {1, 2}) {
    set_num_threads(t);
    REQUIRE(add(a, b).to_vector() == want_add);  // one rounding per element: exact
    REQUIRE(mul(a, s).to_vector() == want_mul);
  }
  set_num_threads(threads);
}

TEST_CASE("exp_fast: accuracy against libm in double, range ends, NaN", "[ops][elementwise]") {
  double worst = 0;
  float worst_x = 0;
  for (int i = 0; i <= 200000; ++i) {
    const float x = -87.0f + 175.0f * float(i) / 200000.0f;  // [-87, 88]
    const double want = std::exp(double(x));
    const double rel = std::abs(double(exp_fast(x)) - want) / want;
    if (rel > worst) worst = rel, worst_x = x;
  }
  INFO("worst relative error " << worst << " at x = " << worst_x);
  REQUIRE(worst < 2.5e-7);  // ~2 ulp
  REQUIRE(exp_fast(0.0f) == 1.0f);
  REQUIRE(exp_fast(-100.0f) == 0.0f);
  REQUIRE(exp_fast(-std::numeric_limits<float>::infinity()) == 0.0f);
  REQUIRE(std::isinf(exp_fast(100.0f)));
  REQUIRE(std::isinf(exp_fast(std::numeric_limits<float>::infinity())));
  REQUIRE(std::isnan(exp_fast(std::numeric_limits<float>::quiet_NaN())));
  // the ops built on it saturate cleanly
  const std::vector<float> s = sigmoid(Tensor::from_vector({3}, {-100, 0, 100})).to_vector();
  REQUIRE(s == std::vector<float>{0.0f, 0.5f, 1.0f});
  REQUIRE(silu(Tensor::from_vector({1}, {-100})).item() == 0.0f);
}
