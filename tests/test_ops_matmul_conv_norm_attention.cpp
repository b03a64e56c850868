// The ops over the heavy kernels: matmul, linear, conv3d, group_norm, group_norm_silu, attention3d,
// and softmax. Hand-worked forward values; gradient checks use the templated *_ref kernels in double
// (tensor/kernels/*.h) while the float op runs the dispatched (fast) kernels, so the wiring check
// also tests fast against reference.
#include <catch2/catch.hpp>
#include <cmath>

#include "gradcheck.h"
#include "tensor/kernels/attention.h"
#include "tensor/kernels/conv3d.h"
#include "tensor/kernels/gemm.h"
#include "tensor/kernels/group_norm.h"
#include "tensor/ops.h"
#include "tensor/ops/softmax_ref.h"

using namespace genudc;
using gc::DVec;

namespace {

const DVec kNone;

gc::OpCase conv_case(const Conv3dShape& s, bool bias) {
  const Shape xs{s.N, s.Cin, s.D, s.H, s.W}, ws{s.Cout, s.Cin, s.K, s.K, s.K}, ys{s.N, s.Cout, s.OD(), s.OH(), s.OW()};
  gc::OpCase c;
  std::ostringstream name;
  name << "conv3d x" << xs.str() << " k" << s.K << " s" << s.stride << " p" << s.pad << (bias ? " bias" : "");
  c.name = name.str();
  c.inputs = {{xs, -1, 1, true}, {ws, -0.5, 0.5, true}};
  if (bias) c.inputs.push_back({Shape{s.Cout}, -1, 1, true});
  c.out_shape = ys;
  c.ref_fwd = [s, bias, ys](const std::vector<DVec>& in) {
    DVec y(size_t(ys.numel()));
    conv3d_fwd_ref<double>(s, in[0].data(), in[1].data(), bias ? in[2].data() : nullptr, y.data());
    return y;
  };
  c.ref_bwd = [s, bias](const std::vector<DVec>& in, const DVec& g, std::vector<DVec>& gin) {
    conv3d_bwd_data_ref<double>(s, g.data(), in[1].data(), gin[0].data());
    conv3d_bwd_weights_ref<double>(s, in[0].data(), g.data(), gin[1].data(), bias ? gin[2].data() : nullptr);
  };
  c.op = [s, bias](const std::vector<Tensor>& in) {
    return conv3d(in[0], in[1], bias ? in[2] : Tensor(), s.stride, s.pad);
  };
  return c;
}

gc::OpCase group_norm_case(const Shape& xs, int G, bool affine, bool silu) {
  const int N = int(xs[0]), C = int(xs[1]);
  const GroupNormShape s{N, C, G, xs.numel() / (N * C), 1e-5f, silu};
  gc::OpCase c;
  c.name = std::string(silu ? "group_norm_silu " : "group_norm ") + xs.str() + (affine ? " affine" : "");
  c.inputs = {{xs, -2, 3, true}};
  if (affine) c.inputs.push_back({Shape{C}, 0.5, 1.5, true}), c.inputs.push_back({Shape{C}, -1, 1, true});
  c.out_shape = xs;
  auto fwd = [s, affine](const std::vector<DVec>& in, DVec& y, DVec& mean, DVec& rstd) {
    y.resize(in[0].size());
    mean.resize(size_t(s.N * s.G));
    rstd.resize(size_t(s.N * s.G));
    group_norm_fwd_ref<double>(s, in[0].data(), affine ? in[1].data() : nullptr, affine ? in[2].data() : nullptr,
                               y.data(), mean.data(), rstd.data());
  };
  c.ref_fwd = [fwd](const std::vector<DVec>& in) {
    DVec y, m, r;
    fwd(in, y, m, r);
    return y;
  };
  c.ref_bwd = [fwd, s, affine](const std::vector<DVec>& in, const DVec& g, std::vector<DVec>& gin) {
    DVec y, m, r;
    fwd(in, y, m, r);
    group_norm_bwd_ref<double>(s, in[0].data(), affine ? in[1].data() : nullptr, affine ? in[2].data() : nullptr,
                               m.data(), r.data(), g.data(), gin[0].data(), affine ? gin[1].data() : nullptr,
                               affine ? gin[2].data() : nullptr);
  };
  c.op = [G, affine, silu](const std::vector<Tensor>& in) {
    const Tensor gamma = affine ? in[1] : Tensor(), beta = affine ? in[2] : Tensor();
    return silu ? group_norm_silu(in[0], G, gamma, beta) : group_norm(in[0], G, gamma, beta);
  };
  return c;
}

gc::OpCase attention_case(const Shape& xs, int heads) {
  const int N = int(xs[0]), C = int(xs[1]), T = int(xs.numel() / (xs[0] * xs[1])), Dh = C / heads;
  const AttentionShape s{N * heads, Dh, T, float(1.0 / std::sqrt(double(Dh)))};
  gc::OpCase c;
  c.name = "attention3d " + xs.str() + " heads " + std::to_string(heads);
  c.inputs = {{xs, -1.5, 1.5, true}, {xs, -1.5, 1.5, true}, {xs, -1, 1, true}};
  c.out_shape = xs;
  c.ref_fwd = [s](const std::vector<DVec>& in) {
    DVec o(in[0].size()), lse(size_t(s.B * s.T));
    attention_fwd_ref<double>(s, in[0].data(), in[1].data(), in[2].data(), o.data(), lse.data());
    return o;
  };
  c.ref_bwd = [s](const std::vector<DVec>& in, const DVec& g, std::vector<DVec>& gin) {
    DVec o(in[0].size()), lse(size_t(s.B * s.T));
    attention_fwd_ref<double>(s, in[0].data(), in[1].data(), in[2].data(), o.data(), lse.data());
    attention_bwd_ref<double>(s, in[0].data(), in[1].data(), in[2].data(), o.data(), lse.data(), g.data(),
                              gin[0].data(), gin[1].data(), gin[2].data());
  };
  c.op = [heads](const std::vector<Tensor>& in) { return attention3d(in[0], in[1], in[2], heads); };
  return c;
}

// a (batch, M, K) @ b (batch, K, N), or b (K, N) shared when shared_b
gc::OpCase matmul_case(int64_t batch, int64_t M, int64_t K, int64_t N, bool shared_b) {
  const Shape as{batch, M, K}, bs = shared_b ? Shape{K, N} : Shape{batch, K, N}, ys{batch, M, N};
  gc::OpCase c;
  c.name = "matmul " + as.str() + " @ " + bs.str();
  c.inputs = gc::inputs_of({as, bs});
  c.out_shape = ys;
  const int64_t b_step = shared_b ? 0 : K * N;
  c.ref_fwd = [=](const std::vector<DVec>& in) {
    DVec y(size_t(ys.numel()));
    for (int64_t i = 0; i < batch; ++i)
      gemm_ref<double>(false, false, M, N, K, 1.0, in[0].data() + i * M * K, K, in[1].data() + i * b_step, N, 0.0,
                       y.data() + i * M * N, N);
    return y;
  };
  c.ref_bwd = [=](const std::vector<DVec>& in, const DVec& g, std::vector<DVec>& gin) {
    for (int64_t i = 0; i < batch; ++i) {
      gemm_ref<double>(false, true, M, K, N, 1.0, g.data() + i * M * N, N, in[1].data() + i * b_step, N, 1.0,
                       gin[0].data() + i * M * K, K);
      gemm_ref<double>(true, false, K, N, M, 1.0, in[0].data() + i * M * K, K, g.data() + i * M * N, N, 1.0,
                       gin[1].data() + i * b_step, N);
    }
  };
  c.op = [](const std::vector<Tensor>& in) { return matmul(in[0], in[1]); };
  return c;
}

gc::OpCase linear_case(const Shape& xs, int64_t OUT, bool bias) {
  const int64_t IN = xs[xs.rank - 1], R = xs.numel() / IN;
  Shape ys = xs;
  ys[xs.rank - 1] = OUT;
  gc::OpCase c;
  c.name = "linear " + xs.str() + " -> " + std::to_string(OUT) + (bias ? " bias" : "");
  c.inputs = gc::inputs_of({xs, Shape{OUT, IN}});
  if (bias) c.inputs.push_back({Shape{OUT}, -1, 1, true});
  c.out_shape = ys;
  c.ref_fwd = [=](const std::vector<DVec>& in) {
    DVec y(size_t(R * OUT));
    for (int64_t r = 0; r < R; ++r)
      for (int64_t o = 0; o < OUT; ++o) {
        double s = bias ? in[2][size_t(o)] : 0.0;
        for (int64_t i = 0; i < IN; ++i) s += in[0][size_t(r * IN + i)] * in[1][size_t(o * IN + i)];
        y[size_t(r * OUT + o)] = s;
      }
    return y;
  };
  c.ref_bwd = [=](const std::vector<DVec>& in, const DVec& g, std::vector<DVec>& gin) {
    for (int64_t r = 0; r < R; ++r)
      for (int64_t o = 0; o < OUT; ++o) {
        const double go = g[size_t(r * OUT + o)];
        for (int64_t i = 0; i < IN; ++i) {
          gin[0][size_t(r * IN + i)] += go * in[1][size_t(o * IN + i)];
          gin[1][size_t(o * IN + i)] += go * in[0][size_t(r * IN + i)];
        }
        if (bias) gin[2][size_t(o)] += go;
      }
  };
  c.op = [bias](const std::vector<Tensor>& in) { return linear(in[0], in[1], bias ? in[2] : Tensor()); };
  return c;
}

gc::OpCase softmax_case(const Shape& xs) {
  const int64_t L = xs[xs.rank - 1], R = xs.numel() / L;
  gc::OpCase c;
  c.name = "softmax " + xs.str();
  c.inputs = {{xs, -3, 3, true}};
  c.out_shape = xs;
  c.ref_fwd = [R, L](const std::vector<DVec>& in) {
    DVec y(in[0].size());
    softmax_fwd_ref(R, L, in[0].data(), y.data());
    return y;
  };
  c.ref_bwd = [R, L](const std::vector<DVec>& in, const DVec& g, std::vector<DVec>& gin) {
    DVec y(in[0].size());
    softmax_fwd_ref(R, L, in[0].data(), y.data());
    softmax_bwd_ref(R, L, y.data(), g.data(), gin[0].data());
  };
  c.op = [](const std::vector<Tensor>& in) { return softmax(in[0]); };
  return c;
}

// Conv gradient checks perturb a subset: each perturbation re-runs the whole double convolution.
gc::Options conv_options() {
  gc::Options o;
  o.max_checked = 250;
  return o;
}

}  // namespace

TEST_CASE("matmul/linear: hand-worked values and shape errors", "[ops][matmul]") {
  const Tensor a = Tensor::from_vector({2, 3}, {1, 2, 3, 4, 5, 6}), b = Tensor::from_vector({3, 2}, {7, 8, 9, 10, 11, 12});
  REQUIRE(matmul(a, b).to_vector() == std::vector<float>{58, 64, 139, 154});
  // batched: the second batch is the first scaled by 2 -> product scaled by 4 when both are
  const Tensor a2 = concat({reshape(a, {1, 2, 3}), reshape(a * 2.0f, {1, 2, 3})}, 0);
  const Tensor b2 = concat({reshape(b, {1, 3, 2}), reshape(b * 2.0f, {1, 3, 2})}, 0);
  REQUIRE(matmul(a2, b2).to_vector() == std::vector<float>{58, 64, 139, 154, 232, 256, 556, 616});
  REQUIRE(matmul(a2, b).to_vector() == std::vector<float>{58, 64, 139, 154, 116, 128, 278, 308});
  // linear: y = x W^T + b
  const Tensor w = Tensor::from_vector({2, 3}, {1, 0, -1, 0.5f, 0.5f, 0.5f}), bias = Tensor::from_vector({2}, {10, 20});
  REQUIRE(linear(a, w, bias).to_vector() == std::vector<float>{1 - 3 + 10, 3 + 20, 4 - 6 + 10, 7.5f + 20});
  REQUIRE(linear(a, w, Tensor()).to_vector() == std::vector<float>{-2, 3, -2, 7.5f});
  REQUIRE_THROWS_WITH(matmul(a, a), Catch::Contains("(2, 3)"));
  REQUIRE_THROWS_WITH(linear(a, b, Tensor()), Catch::Contains("(3, 2)"));
}

TEST_CASE("matmul/linear: gradient checks", "[ops][matmul][grad]") {
  REQUIRE_GRADCHECK(matmul_case(1, 5, 3, 7, false));
  REQUIRE_GRADCHECK(matmul_case(3, 5, 6, 3, false));
  REQUIRE_GRADCHECK(matmul_case(2, 5, 4, 3, true));
  REQUIRE_GRADCHECK(linear_case({2, 3, 5}, 6, true));
  REQUIRE_GRADCHECK(linear_case({7, 6}, 3, false));
}

TEST_CASE("conv3d: hand-worked values", "[ops][conv3d]") {
  // ones (1, 1, 3, 3, 3) * ones 3x3x3, padding 1: each output counts its in-bounds neighbours
  const Tensor x = Tensor::ones({1, 1, 3, 3, 3}), w = Tensor::ones({1, 1, 3, 3, 3});
  const Tensor y = conv3d(x, w, Tensor(), 1, 1);
  REQUIRE(y.shape() == Shape{1, 1, 3, 3, 3});
  REQUIRE(y.at({0, 0, 1, 1, 1}) == 27.0f);  // centre
  REQUIRE(y.at({0, 0, 0, 0, 0}) == 8.0f);   // corner
  REQUIRE(y.at({0, 0, 0, 1, 1}) == 18.0f);  // face centre
  REQUIRE(y.at({0, 0, 0, 0, 1}) == 12.0f);  // edge centre
  // stride 2 keeps outputs 0 and 2 per dim: the corners, 8 each; plus a bias
  const Tensor y2 = conv3d(x, w, Tensor::from_vector({1}, {0.5f}), 2, 1);
  REQUIRE(y2.shape() == Shape{1, 1, 2, 2, 2});
  REQUIRE(y2.to_vector() == std::vector<float>(8, 8.5f));
  // k1: a per-voxel channel mix y[o] = sum_c w[o, c] x[c] + b[o]
  const Tensor x2 = Tensor::from_vector({1, 2, 1, 1, 2}, {1, 2, 3, 4});  // c0 = (1, 2), c1 = (3, 4)
  const Tensor w1 = Tensor::from_vector({3, 2, 1, 1, 1}, {1, 1, 1, -1, 2, 0});
  const Tensor y1 = conv3d(x2, w1, Tensor::from_vector({3}, {0, 1, 2}), 1, 0);
  REQUIRE(y1.to_vector() == std::vector<float>{4, 6, -1, -1, 4, 6});
  REQUIRE_THROWS_WITH(conv3d(x, Tensor::ones({1, 2, 3, 3, 3}), Tensor()), Catch::Contains("(1, 2, 3, 3, 3)"));
  REQUIRE_THROWS_WITH(conv3d(x, w, Tensor(), 3, 1), Catch::Contains("stride 3"));
}

TEST_CASE("conv3d: gradient checks (k1/k3, stride 1/2, padding 0/1, bias)", "[ops][conv3d][grad]") {
  REQUIRE_GRADCHECK(conv_case({2, 6, 4, 3, 5, 6, 3, 1, 1}, true), conv_options());
  REQUIRE_GRADCHECK(conv_case({2, 6, 4, 5, 3, 6, 3, 2, 1}, true), conv_options());
  REQUIRE_GRADCHECK(conv_case({2, 6, 4, 6, 5, 3, 3, 2, 1}, false), conv_options());
  REQUIRE_GRADCHECK(conv_case({2, 6, 4, 5, 5, 3, 3, 1, 0}, true), conv_options());
  REQUIRE_GRADCHECK(conv_case({2, 6, 4, 3, 5, 6, 1, 1, 0}, true), conv_options());
  REQUIRE_GRADCHECK(conv_case({2, 6, 4, 5, 6, 3, 1, 2, 0}, false), conv_options());
}

TEST_CASE("group_norm / group_norm_silu: hand-worked values and errors", "[ops][norm]") {
  // one group of {1, 2, 3, 4}: mean 2.5, biased variance 1.25
  const Tensor x = Tensor::from_vector({1, 2, 2}, {1, 2, 3, 4});
  const std::vector<float> y = group_norm(x, 1, Tensor(), Tensor()).to_vector();
  const double rs = 1.0 / std::sqrt(1.25 + 1e-5);
  for (int i = 0; i < 4; ++i) REQUIRE(y[size_t(i)] == Approx((i + 1 - 2.5) * rs).epsilon(1e-6));
  // two groups, affine: gamma (2, 3), beta (-1, 1); each group {a, b} normalises to (-1, 1)*~1
  const Tensor x2 = Tensor::from_vector({1, 2, 2}, {5, 7, -1, 3});
  const Tensor gamma = Tensor::from_vector({2}, {2, 3}), beta = Tensor::from_vector({2}, {-1, 1});
  const std::vector<float> y2 = group_norm(x2, 2, gamma, beta, 0.0f).to_vector();
  const std::vector<float> want2 = {-3, 1, -2, 4};
  for (size_t i = 0; i < 4; ++i) REQUIRE(y2[i] == Approx(want2[i]).epsilon(1e-6));
  const std::vector<float> y3 = group_norm_silu(x2, 2, gamma, beta, 0.0f).to_vector();
  for (size_t i = 0; i < 4; ++i) REQUIRE(y3[i] == Approx(y2[i] / (1 + std::exp(-double(y2[i])))).epsilon(1e-6));
  REQUIRE_THROWS_WITH(group_norm(Tensor::zeros({2, 6, 3}), 4, Tensor(), Tensor()), Catch::Contains("6 channels"));
  REQUIRE_THROWS_WITH(group_norm(Tensor::zeros({2, 6, 3}), 3, Tensor::ones({5}), Tensor()), Catch::Contains("(5)"));
}

TEST_CASE("group_norm / group_norm_silu: gradient checks", "[ops][norm][grad]") {
  for (bool silu : {false, true}) {
    REQUIRE_GRADCHECK(group_norm_case({2, 6, 3, 5, 3}, 3, true, silu));
    REQUIRE_GRADCHECK(group_norm_case({2, 6, 5, 3, 6}, 2, false, silu));
    REQUIRE_GRADCHECK(group_norm_case({3, 6, 5}, 6, true, silu));
  }
}

TEST_CASE("softmax: hand-worked values, stability, gradient checks", "[ops][norm][grad]") {
  const std::vector<float> y = softmax(Tensor::from_vector({1, 3}, {0, std::log(2.0f), std::log(3.0f)})).to_vector();
  REQUIRE(y[0] == Approx(1 / 6.0));
  REQUIRE(y[1] == Approx(2 / 6.0));
  REQUIRE(y[2] == Approx(3 / 6.0));
  REQUIRE(softmax(Tensor::from_vector({2}, {1000, 1000})).to_vector() == std::vector<float>{0.5f, 0.5f});
  REQUIRE_GRADCHECK(softmax_case({2, 6, 5}));
  REQUIRE_GRADCHECK(softmax_case({3, 7}));
  REQUIRE_GRADCHECK(softmax_case({4, 1}));
}

TEST_CASE("attention3d: hand-worked values", "[ops][attention]") {
  // q = 0: every query attends uniformly, o = the mean of v over the tokens, per channel
  const Tensor v = Tensor::from_vector({1, 2, 1, 1, 3}, {1, 2, 6, -3, 0, 0});
  const Tensor z = Tensor::zeros({1, 2, 1, 1, 3});
  REQUIRE(attention3d(z, v, v).to_vector() == std::vector<float>{3, 3, 3, -1, -1, -1});
  // one token: o = v whatever q and k
  const Tensor one = Tensor::from_vector({1, 4, 1, 1, 1}, {1, -2, 3, 4});
  REQUIRE(attention3d(one * 5.0f, one, one, 2).to_vector() == one.to_vector());
  // two heads: head 0 (channels 0, 1) has q = 0 (uniform), head 1 strongly prefers token 1
  const Tensor q = Tensor::from_vector({1, 4, 1, 1, 2}, {0, 0, 0, 0, 50, 50, 0, 0});
  const Tensor k = Tensor::from_vector({1, 4, 1, 1, 2}, {0, 0, 0, 0, -1, 1, 0, 0});
  const Tensor vv = Tensor::from_vector({1, 4, 1, 1, 2}, {2, 4, 1, 3, 5, 7, -1, 1});
  const std::vector<float> o = attention3d(q, k, vv, 2).to_vector();
  REQUIRE(o[0] == Approx(3));
  REQUIRE(o[2] == Approx(2));
  REQUIRE(o[4] == Approx(7).epsilon(1e-5));
  REQUIRE(o[6] == Approx(1).epsilon(1e-5));
  REQUIRE_THROWS_WITH(attention3d(one, one, one, 3), Catch::Contains("4 channels"));
  REQUIRE_THROWS_WITH(attention3d(one, z, one), Catch::Contains("(1, 2, 1, 1, 3)"));
}

TEST_CASE("attention3d: gradient checks, single and multi-head", "[ops][attention][grad]") {
  REQUIRE_GRADCHECK(attention_case({2, 6, 3, 1, 2}, 1));
  REQUIRE_GRADCHECK(attention_case({2, 6, 1, 5, 3}, 3));
  REQUIRE_GRADCHECK(attention_case({1, 6, 3, 3, 1}, 2));
}

TEST_CASE("ops: after backward only the leaves' gradients remain (saved buffers are released)", "[ops][memory]") {
  Rng rng(11);
  // a ResBlock-like graph: h = conv(silu(gn(x))) + temb; y = attention(h, h, h) + x; loss = mse(y, 0)
  Tensor x = Tensor::normal({2, 6, 4, 3, 5}, 0, 1, rng).set_requires_grad();
  Tensor gamma = Tensor::ones({6}).set_requires_grad(), beta = Tensor::zeros({6}).set_requires_grad();
  Tensor w = Tensor::normal({6, 6, 3, 3, 3}, 0, 0.1f, rng).set_requires_grad();
  Tensor b = Tensor::zeros({6}).set_requires_grad();
  Tensor temb = Tensor::normal({2, 6, 1, 1, 1}, 0, 1, rng).set_requires_grad();
  const Tensor target = Tensor::zeros(x.shape());
  const std::vector<Tensor*> leaves = {&x, &gamma, &beta, &w, &b, &temb};
  size_t grad_bytes = 0;  // what the leaves' gradients take, measured through the allocator
  for (const Tensor* t : leaves) {
    const size_t before = allocator_stats().live_bytes;
    const Tensor probe = Tensor::empty(t->shape());
    grad_bytes += allocator_stats().live_bytes - before;
  }
  const size_t live0 = allocator_stats().live_bytes;
  {
    const Tensor h = add(conv3d(silu(group_norm(x, 3, gamma, beta)), w, b, 1, 1), temb);
    const Tensor y = add(attention3d(h, h, h, 2), x);
    mse_loss(y, target).backward();
  }
  REQUIRE(allocator_stats().live_bytes == live0 + grad_bytes);
  for (Tensor* t : leaves) {
    REQUIRE(t->grad().defined());
    t->zero_grad();
  }
  REQUIRE(allocator_stats().live_bytes == live0);
}

TEST_CASE("group_norm: backward adds into an existing input gradient, within rounding of a separate buffer",
          "[ops][norm][grad]") {
  Rng rng(12);
  for (const bool fused : {false, true}) {
    const Tensor x0 = Tensor::normal({2, 6, 4, 3, 5}, 0, 1, rng), gamma = Tensor::normal({6}, 1, 0.3f, rng);
    const Tensor beta = Tensor::normal({6}, 0, 0.3f, rng), w = Tensor::normal({6, 6, 3, 3, 3}, 0, 0.1f, rng);
    const Tensor g = Tensor::normal({2, 6, 4, 3, 5}, 0, 1, rng);
    auto norm = [&](const Tensor& x) {
      return fused ? group_norm_conv3d(x, gamma, beta, w, Tensor(), NormConvOptions{3, 1e-5f, true, 1, 1})
                   : group_norm(x, 3, gamma, beta);
    };
    // residual: x.grad = g (the skip, first) + the GroupNorm's gradient, added in place by the kernel's
    // last FMA (one rounding instead of two: equal within an ulp of the sum, not bit for bit)
    Tensor x = x0.detach().set_requires_grad();
    (sum(norm(x) * g) + sum(x * g)).backward();
    Tensor xs = x0.detach().set_requires_grad();  // the GroupNorm's gradient alone
    sum(norm(xs) * g).backward();
    INFO("fused " << fused);
    for (int64_t i = 0; i < x0.numel(); ++i) {
      const float sum = g.data()[i] + xs.grad().data()[i];
      REQUIRE(x.grad().data()[i] == Approx(sum).epsilon(2e-7).margin(1e-7));
    }
  }
}
