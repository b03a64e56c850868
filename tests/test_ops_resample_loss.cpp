// Nearest upsampling x2, average pooling x2 and the losses (mse, l1, kl_normal): hand-worked values,
// gradient checks against the double reference kernels; and the gradient checker itself.
#include <catch2/catch.hpp>
#include <cmath>

#include "gradcheck.h"
#include "tensor/ops.h"
#include "tensor/ops/loss_ref.h"
#include "tensor/ops/resample_ref.h"
#include "test_kernels_util.h"

using namespace genudc;
using gc::DVec;

namespace {

gc::OpCase upsample_case(const Shape& s) {
  const int64_t P = s[0] * s[1], D = s[2], H = s[3], W = s[4];
  gc::OpCase c;
  c.name = "upsample_nearest2x " + s.str();
  c.inputs = gc::inputs_of({s});
  c.out_shape = Shape{s[0], s[1], 2 * D, 2 * H, 2 * W};
  c.ref_fwd = [=](const std::vector<DVec>& in) {
    DVec y(size_t(P * 8 * D * H * W));
    upsample2x_fwd_ref(P, D, H, W, in[0].data(), y.data());
    return y;
  };
  c.ref_bwd = [=](const std::vector<DVec>&, const DVec& g, std::vector<DVec>& gin) {
    upsample2x_bwd_ref(P, D, H, W, g.data(), gin[0].data());
  };
  c.op = [](const std::vector<Tensor>& in) { return upsample_nearest2x(in[0]); };
  return c;
}

gc::OpCase avgpool_case(const Shape& s) {
  const int64_t P = s[0] * s[1], D = s[2], H = s[3], W = s[4];
  gc::OpCase c;
  c.name = "avg_pool2x " + s.str();
  c.inputs = gc::inputs_of({s});
  c.out_shape = Shape{s[0], s[1], D / 2, H / 2, W / 2};
  c.ref_fwd = [=](const std::vector<DVec>& in) {
    DVec y(size_t(P * D * H * W / 8));
    avgpool2x_fwd_ref(P, D, H, W, in[0].data(), y.data());
    return y;
  };
  c.ref_bwd = [=](const std::vector<DVec>&, const DVec& g, std::vector<DVec>& gin) {
    avgpool2x_bwd_ref(P, D, H, W, g.data(), gin[0].data());
  };
  c.op = [](const std::vector<Tensor>& in) { return avg_pool2x(in[0]); };
  return c;
}

template <LossKind k>
gc::OpCase loss_case(const std::string& name, const Shape& s, Reduction r,
                     Tensor (*fn)(const Tensor&, const Tensor&, Reduction)) {
  const int64_t n = s.numel();
  const double mult = r == Reduction::mean ? 1.0 / double(n) : 1.0;
  gc::OpCase c;
  c.name = name + (r == Reduction::mean ? " mean" : " sum");
  c.inputs = {{s, -1.5, 1.5, true}, {s, -1.5, 1.5, true}};
  c.out_shape = Shape{};
  c.ref_fwd = [=](const std::vector<DVec>& in) { return DVec{loss_fwd_ref<k>(n, in[0].data(), in[1].data(), mult)}; };
  c.ref_bwd = [=](const std::vector<DVec>& in, const DVec& g, std::vector<DVec>& gin) {
    loss_bwd_ref<k>(n, in[0].data(), in[1].data(), g[0] * mult, gin[0].data(), gin[1].data());
  };
  c.op = [fn, r](const std::vector<Tensor>& in) { return fn(in[0], in[1], r); };
  return c;
}

}  // namespace

TEST_CASE("upsample_nearest2x / avg_pool2x: hand-worked values", "[ops][resample]") {
  // (1, 1, 1, 2, 2) = [[1, 2], [3, 4]] -> every value repeated in a 2x2x2 block
  const Tensor x = Tensor::from_vector({1, 1, 1, 2, 2}, {1, 2, 3, 4});
  const Tensor u = upsample_nearest2x(x);
  REQUIRE(u.shape() == Shape{1, 1, 2, 4, 4});
  const std::vector<float> plane = {1, 1, 2, 2, 1, 1, 2, 2, 3, 3, 4, 4, 3, 3, 4, 4};
  std::vector<float> want = plane;
  want.insert(want.end(), plane.begin(), plane.end());
  REQUIRE(u.to_vector() == want);
  // pooling the upsampled tensor gives back x; a 2x2x2 block of 0..7 averages to 3.5
  REQUIRE(avg_pool2x(u).to_vector() == x.to_vector());
  std::vector<float> r(8);
  for (int i = 0; i < 8; ++i) r[size_t(i)] = float(i);
  REQUIRE(avg_pool2x(Tensor::from_vector({1, 1, 2, 2, 2}, r)).item() == 3.5f);
  REQUIRE_THROWS_WITH(avg_pool2x(Tensor::zeros({1, 1, 3, 2, 2})), Catch::Contains("odd") && Catch::Contains("(1, 1, 3, 2, 2)"));
  REQUIRE_THROWS_WITH(upsample_nearest2x(Tensor::zeros({2, 2})), Catch::Contains("(N, C, D, H, W)"));
}

TEST_CASE("upsample_nearest2x / avg_pool2x: gradient checks", "[ops][resample][grad]") {
  REQUIRE_GRADCHECK(upsample_case({2, 6, 3, 5, 3}));
  REQUIRE_GRADCHECK(upsample_case({1, 3, 1, 2, 5}));
  REQUIRE_GRADCHECK(avgpool_case({2, 6, 6, 4, 2}));
  REQUIRE_GRADCHECK(avgpool_case({1, 3, 2, 6, 6}));
}

TEST_CASE("upsample_nearest2x backward: the same bits as the float reference", "[ops][resample]") {
  Rng rng(11);
  // odd extents, one-element dims, and one large enough for the parallel loop
  for (const Shape& s : {Shape{2, 3, 3, 2, 5}, Shape{1, 2, 1, 4, 17}, Shape{2, 8, 8, 8, 9}}) {
    INFO(s.str());
    const int64_t P = s[0] * s[1], D = s[2], H = s[3], W = s[4];
    const auto g = genudc::testing::random_vec<float>(size_t(P * 8 * D * H * W), rng);
    std::vector<float> ref(size_t(P * D * H * W), 0.f);
    upsample2x_bwd_ref<float>(P, D, H, W, g.data(), ref.data());
    Tensor x = Tensor::zeros(s);
    x.set_requires_grad();
    upsample_nearest2x(x).backward(Tensor::from_vector(Shape{s[0], s[1], 2 * D, 2 * H, 2 * W}, g));
    CHECK(x.grad().to_vector() == ref);
  }
}

TEST_CASE("losses: hand-worked values", "[ops][loss]") {
  const Tensor p = Tensor::from_vector({2, 2}, {1, -2, 3, 0.5f}), t = Tensor::from_vector({2, 2}, {0, 1, 3, -0.5f});
  // diffs 1, -3, 0, 1
  REQUIRE(mse_loss(p, t).item() == Approx((1 + 9 + 0 + 1) / 4.0));
  REQUIRE(mse_loss(p, t, Reduction::sum).item() == Approx(11.0));
  REQUIRE(l1_loss(p, t).item() == Approx(5 / 4.0));
  REQUIRE(l1_loss(p, t, Reduction::sum).item() == Approx(5.0));
  // KL(N(mu, e^lv) || N(0, 1)) = 0.5 (mu^2 + e^lv - 1 - lv): 0 at mu = 0, lv = 0
  const Tensor mu = Tensor::from_vector({3}, {0, 1, 0}), lv = Tensor::from_vector({3}, {0, 0, std::log(4.0f)});
  REQUIRE(kl_normal(mu, lv, Reduction::sum).item() == Approx(0 + 0.5 + 0.5 * (4 - 1 - std::log(4.0))));
  REQUIRE(kl_normal(Tensor::zeros({5}), Tensor::zeros({5})).item() == 0.0f);
  REQUIRE_THROWS_WITH(mse_loss(p, Tensor::zeros({4})), Catch::Contains("mse_loss") && Catch::Contains("(2, 2)"));
  // gradient of mean mse by hand: 2 (p - t) / n
  Tensor pg = p.clone().set_requires_grad();
  mse_loss(pg, t).backward();
  REQUIRE(pg.grad().to_vector() == std::vector<float>{0.5f, -1.5f, 0.0f, 0.5f});
}

TEST_CASE("losses: gradient checks", "[ops][loss][grad]") {
  const Shape s{2, 6, 3, 5, 3};
  for (Reduction r : {Reduction::mean, Reduction::sum}) {
    REQUIRE_GRADCHECK(loss_case<LossKind::mse>("mse_loss", s, r, &mse_loss));
    REQUIRE_GRADCHECK(loss_case<LossKind::l1>("l1_loss", s, r, &l1_loss));
    REQUIRE_GRADCHECK(loss_case<LossKind::kl_normal>("kl_normal", s, r, &kl_normal));
  }
}

TEST_CASE("gradcheck: a wrong backward fails and names the element", "[grad]") {
  // exp with a backward that is wrong at one element only
  gc::OpCase c;
  c.name = "broken_exp";
  c.inputs = gc::inputs_of({Shape{3, 5}});
  c.out_shape = Shape{3, 5};
  c.ref_fwd = [](const std::vector<DVec>& in) {
    DVec y(in[0].size());
    for (size_t i = 0; i < y.size(); ++i) y[i] = std::exp(in[0][i]);
    return y;
  };
  c.ref_bwd = [](const std::vector<DVec>& in, const DVec& g, std::vector<DVec>& gin) {
    for (size_t i = 0; i < g.size(); ++i) gin[0][i] += g[i] * std::exp(in[0][i]) * (i == 7 ? 1.01 : 1.0);
  };
  c.op = [](const std::vector<Tensor>& in) { return exp(in[0]); };
  gc::Report rep = gc::gradcheck(c);
  REQUIRE_FALSE(rep.ok);
  REQUIRE_THAT(rep.message, Catch::Contains("gradient FAILED") && Catch::Contains("input 0[1, 2]"));
  // the tape (correct exp) disagrees with the broken reference at the same element
  REQUIRE_THAT(rep.message, Catch::Contains("float backward FAILED") && Catch::Contains("at [1, 2]"));
  // a float op whose forward is off is caught by the wiring check
  c.ref_bwd = [](const std::vector<DVec>& in, const DVec& g, std::vector<DVec>& gin) {
    for (size_t i = 0; i < g.size(); ++i) gin[0][i] += g[i] * std::exp(in[0][i]);
  };
  c.op = [](const std::vector<Tensor>& in) { return add_scalar(exp(in[0]), 1e-3f); };
  rep = gc::gradcheck(c);
  REQUIRE_FALSE(rep.ok);
  REQUIRE_THAT(rep.message, Catch::Contains("gradient ok") && Catch::Contains("float forward FAILED"));
  // an op that overwrites instead of accumulating fails the accumulation check
  c.op = [](const std::vector<Tensor>& in) {
    Tensor y = exp(in[0]).detach();
    Tensor x = in[0];
    record(y, "overwriting_exp", {x}, [x](const Tensor& g) { x.impl()->grad = mul(g, exp(x)); });
    return y;
  };
  rep = gc::gradcheck(c);
  REQUIRE_FALSE(rep.ok);
  REQUIRE_THAT(rep.message, Catch::Contains("accumulation FAILED"));
}
