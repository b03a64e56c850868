// group_norm_conv3d and upsample_conv3d (tensor/ops/conv_recompute.cpp): conv3d of a prologue whose output
// the tape does not keep. Gradient checks against the double reference kernels composed (the prologue's
// reference, then conv3d_fwd_ref; backward the other way round), the same bits as the two ops in float,
// and the memory they exist for: one conv-input-sized tensor less kept by the tape.
#include <catch2/catch.hpp>

#include <functional>
#include <vector>

#include "gradcheck.h"
#include "tensor/kernels/bf16.h"
#include "tensor/kernels/conv3d.h"
#include "tensor/kernels/group_norm.h"
#include "tensor/ops.h"
#include "tensor/ops/resample_ref.h"
#include "tensor/precision.h"
#include "tensor/storage.h"

using namespace genudc;
using gc::DVec;

namespace {

// x (N, Cin, D, H, W) with G groups; weight (Cout, Cin, K, K, K) of conv c; affine and bias optional.
struct NormConvCase {
  Conv3dShape c;
  int G;
  bool silu, affine, bias;
};

gc::OpCase norm_conv_case(const NormConvCase& k) {
  const Conv3dShape& s = k.c;
  const Shape xs{s.N, s.Cin, s.D, s.H, s.W}, ws{s.Cout, s.Cin, s.K, s.K, s.K};
  const GroupNormShape ns{s.N, s.Cin, k.G, int64_t(s.D) * s.H * s.W, 1e-5f, k.silu};
  gc::OpCase c;
  c.name = std::string(k.silu ? "group_norm_silu_conv3d " : "group_norm_conv3d ") + xs.str() + " k" +
           std::to_string(s.K) + " s" + std::to_string(s.stride) + (k.affine ? " affine" : "") +
           (k.bias ? " bias" : "");
  c.inputs = {{xs, -2, 3, true}};
  if (k.affine) c.inputs.push_back({Shape{s.Cin}, 0.5, 1.5, true}), c.inputs.push_back({Shape{s.Cin}, -1, 1, true});
  const size_t iw = c.inputs.size();  // weight, then bias
  c.inputs.push_back({ws, -0.5, 0.5, true});
  if (k.bias) c.inputs.push_back({Shape{s.Cout}, -1, 1, true});
  c.out_shape = Shape{s.N, s.Cout, s.OD(), s.OH(), s.OW()};
  // a = the normalised tensor, with its statistics
  auto norm = [k, ns](const std::vector<DVec>& in, DVec& a, DVec& mean, DVec& rstd) {
    a.resize(in[0].size());
    mean.resize(size_t(ns.N * ns.G));
    rstd.resize(size_t(ns.N * ns.G));
    group_norm_fwd_ref<double>(ns, in[0].data(), k.affine ? in[1].data() : nullptr, k.affine ? in[2].data() : nullptr,
                               a.data(), mean.data(), rstd.data());
  };
  const int64_t out_n = c.out_shape.numel();
  c.ref_fwd = [=](const std::vector<DVec>& in) {
    DVec a, m, r, y(static_cast<size_t>(out_n));
    norm(in, a, m, r);
    conv3d_fwd_ref<double>(s, a.data(), in[iw].data(), k.bias ? in[iw + 1].data() : nullptr, y.data());
    return y;
  };
  c.ref_bwd = [=](const std::vector<DVec>& in, const DVec& g, std::vector<DVec>& gin) {
    DVec a, m, r;
    norm(in, a, m, r);
    DVec ga(a.size(), 0.0);
    conv3d_bwd_data_ref<double>(s, g.data(), in[iw].data(), ga.data());
    conv3d_bwd_weights_ref<double>(s, a.data(), g.data(), gin[iw].data(), k.bias ? gin[iw + 1].data() : nullptr);
    group_norm_bwd_ref<double>(ns, in[0].data(), k.affine ? in[1].data() : nullptr, k.affine ? in[2].data() : nullptr,
                               m.data(), r.data(), ga.data(), gin[0].data(), k.affine ? gin[1].data() : nullptr,
                               k.affine ? gin[2].data() : nullptr);
  };
  c.op = [k, iw](const std::vector<Tensor>& in) {
    NormConvOptions o;
    o.groups = k.G, o.silu = k.silu, o.stride = k.c.stride, o.padding = k.c.pad;
    return group_norm_conv3d(in[0], k.affine ? in[1] : Tensor(), k.affine ? in[2] : Tensor(), in[iw],
                             k.bias ? in[iw + 1] : Tensor(), o);
  };
  return c;
}

// x (N, C, D, H, W) upsampled, then conv c (c.D = 2 D etc.)
gc::OpCase upsample_conv_case(const Conv3dShape& c, bool bias) {
  const int64_t D = c.D / 2, H = c.H / 2, W = c.W / 2, P = int64_t(c.N) * c.Cin;
  const Shape xs{c.N, c.Cin, D, H, W}, ws{c.Cout, c.Cin, c.K, c.K, c.K};
  gc::OpCase oc;
  oc.name = "upsample_conv3d " + xs.str() + " k" + std::to_string(c.K) + " s" + std::to_string(c.stride);
  oc.inputs = {{xs, -2, 2, true}, {ws, -0.5, 0.5, true}};
  if (bias) oc.inputs.push_back({Shape{c.Cout}, -1, 1, true});
  oc.out_shape = Shape{c.N, c.Cout, c.OD(), c.OH(), c.OW()};
  const size_t up_n = size_t(P * 8 * D * H * W);
  const int64_t out_n = oc.out_shape.numel();
  oc.ref_fwd = [=](const std::vector<DVec>& in) {
    DVec u(up_n), y(static_cast<size_t>(out_n));
    upsample2x_fwd_ref<double>(P, D, H, W, in[0].data(), u.data());
    conv3d_fwd_ref<double>(c, u.data(), in[1].data(), bias ? in[2].data() : nullptr, y.data());
    return y;
  };
  oc.ref_bwd = [=](const std::vector<DVec>& in, const DVec& g, std::vector<DVec>& gin) {
    DVec u(up_n), gu(up_n, 0.0);
    upsample2x_fwd_ref<double>(P, D, H, W, in[0].data(), u.data());
    conv3d_bwd_data_ref<double>(c, g.data(), in[1].data(), gu.data());
    conv3d_bwd_weights_ref<double>(c, u.data(), g.data(), gin[1].data(), bias ? gin[2].data() : nullptr);
    upsample2x_bwd_ref<double>(P, D, H, W, gu.data(), gin[0].data());
  };
  oc.op = [c, bias](const std::vector<Tensor>& in) {
    return upsample_conv3d(in[0], in[1], bias ? in[2] : Tensor(), c.stride, c.pad);
  };
  return oc;
}

// The operands of a norm + conv of Cout outputs, kernel K, on x of shape xs; all require grad.
struct NormConvOperands {
  Tensor x, gamma, beta, w, b;
  NormConvOperands(const Shape& xs, int Cout, int K, Rng& rng)
      : x(Tensor::normal(xs, 0.5f, 2, rng).set_requires_grad()),
        gamma(Tensor::uniform({xs[1]}, 0.5f, 1.5f, rng).set_requires_grad()),
        beta(Tensor::uniform({xs[1]}, -1, 1, rng).set_requires_grad()),
        w(Tensor::normal({Cout, xs[1], K, K, K}, 0, 0.2f, rng).set_requires_grad()),
        b(Tensor::normal({Cout}, 0, 1, rng).set_requires_grad()) {}
};

// y = run(fused) for fused = 0 (the ops one after another) and 1 (the fused op): forward values and the
// gradients of every leaf, compared bit for bit.
void require_same_bits(const std::vector<Tensor*>& leaves, const std::function<Tensor(bool)>& run) {
  std::vector<std::vector<float>> grads[2];
  std::vector<float> ys[2];
  for (int fused = 0; fused < 2; ++fused) {
    const Tensor y = run(fused == 1);
    ys[fused] = y.to_vector();
    Rng rg(9);
    sum(y * Tensor::normal(y.shape(), 0, 1, rg)).backward();
    for (Tensor* t : leaves) {  // (gamma and beta get none for upsample_conv3d)
      grads[fused].push_back(t->grad().defined() ? t->grad().to_vector() : std::vector<float>());
      t->zero_grad();
    }
  }
  REQUIRE(ys[0] == ys[1]);
  for (size_t i = 0; i < leaves.size(); ++i) REQUIRE(grads[0][i] == grads[1][i]);
}

// A fused op and the two ops it stands for on the same inputs. G = 0: upsample_conv3d, else
// group_norm_conv3d with G groups.
void check_same_bits_as_two_ops(const Shape& xs, int G, int Cout, int K, int stride, bool silu) {
  Rng rng(7);
  NormConvOperands p(xs, Cout, K, rng);
  const int pad = K == 3 ? 1 : 0;
  NormConvOptions o;
  o.groups = G, o.silu = silu, o.stride = stride, o.padding = pad;
  require_same_bits({&p.x, &p.gamma, &p.beta, &p.w, &p.b}, [&](bool fused) {
    if (G == 0)
      return fused ? upsample_conv3d(p.x, p.w, p.b, stride, pad) : conv3d(upsample_nearest2x(p.x), p.w, p.b, stride, pad);
    if (fused) return group_norm_conv3d(p.x, p.gamma, p.beta, p.w, p.b, o);
    return conv3d(silu ? group_norm_silu(p.x, G, p.gamma, p.beta) : group_norm(p.x, G, p.gamma, p.beta), p.w, p.b,
                  stride, pad);
  });
}

// group_norm_conv3d_add and add(res, group_norm_conv3d(...)). identity: res = x itself (times 1: a node of
// its own; Cout = Cin, stride 1: the ResBlock without a skip conv), so x gets two gradients; else res a leaf.
void check_add_same_bits_as_two_ops(const Shape& xs, int Cout, int K, int stride, bool identity) {
  Rng rng(8);
  NormConvOperands p(xs, Cout, K, rng);
  const int pad = K == 3 ? 1 : 0;
  NormConvOptions o;
  o.groups = 4, o.stride = stride, o.padding = pad;
  const Conv3dShape cs{int(xs[0]), int(xs[1]), Cout, int(xs[2]), int(xs[3]), int(xs[4]), K, stride, pad};
  Tensor r = Tensor::normal({cs.N, Cout, cs.OD(), cs.OH(), cs.OW()}, 0, 1, rng).set_requires_grad();
  require_same_bits({&p.x, &p.gamma, &p.beta, &p.w, &p.b, &r}, [&](bool fused) {
    const Tensor res = identity ? p.x * 1.0f : r;
    return fused ? group_norm_conv3d_add(p.x, p.gamma, p.beta, p.w, p.b, o, res)
                 : add(res, group_norm_conv3d(p.x, p.gamma, p.beta, p.w, p.b, o));
  });
}

}  // namespace

TEST_CASE("group_norm_conv3d, upsample_conv3d: gradient checks against the composed reference kernels",
          "[ops][norm][conv3d][grad]") {
  gc::Options opt;
  opt.max_checked = 250;
  for (bool silu : {true, false}) {
    REQUIRE_GRADCHECK(norm_conv_case({{2, 6, 4, 3, 5, 4, 3, 1, 1}, 3, silu, true, true}), opt);
    REQUIRE_GRADCHECK(norm_conv_case({{2, 6, 4, 5, 3, 4, 3, 2, 1}, 2, silu, false, true}), opt);
    REQUIRE_GRADCHECK(norm_conv_case({{1, 6, 3, 4, 5, 9, 1, 1, 0}, 6, silu, true, false}), opt);
  }
  REQUIRE_GRADCHECK(upsample_conv_case({2, 3, 4, 4, 6, 2, 3, 1, 1}, true), opt);
  REQUIRE_GRADCHECK(upsample_conv_case({1, 4, 3, 6, 4, 4, 3, 2, 1}, false), opt);
  REQUIRE_GRADCHECK(upsample_conv_case({1, 5, 2, 2, 4, 4, 1, 1, 0}, true), opt);
}

TEST_CASE("group_norm_conv3d, upsample_conv3d: the same bits as the two ops, forward and every gradient",
          "[ops][norm][conv3d]") {
  // sizes past the SIMD widths and the conv kernels' tiles, odd extents (tails)
  check_same_bits_as_two_ops({2, 16, 9, 7, 11}, 4, 24, 3, 1, true);
  check_same_bits_as_two_ops({1, 32, 8, 8, 8}, 8, 16, 3, 2, true);
  check_same_bits_as_two_ops({2, 16, 5, 6, 7}, 16, 48, 1, 1, false);
  check_same_bits_as_two_ops({2, 16, 5, 4, 7}, 0, 24, 3, 1, true);  // upsample_conv3d
  if (has_avx512_bf16()) {
    const PrecisionScope bf16(Precision::bf16);
    check_same_bits_as_two_ops({2, 16, 9, 7, 11}, 4, 24, 3, 1, true);
    check_same_bits_as_two_ops({2, 16, 5, 4, 7}, 0, 24, 3, 1, true);
  }
}

TEST_CASE("group_norm_conv3d_add: the same bits as add(res, group_norm_conv3d), forward and every gradient",
          "[ops][norm][conv3d]") {
  // Winograd (the residual added as it stores), a gather kernel (stride 2) and the pointwise GEMM (added after)
  for (bool identity : {false, true}) check_add_same_bits_as_two_ops({2, 32, 9, 7, 11}, 32, 3, 1, identity);
  check_add_same_bits_as_two_ops({1, 32, 8, 8, 8}, 16, 3, 2, false);
  check_add_same_bits_as_two_ops({2, 16, 5, 6, 7}, 48, 1, 1, false);
  // the first shape runs the residual store (else both sides would be add)
  const Conv3dShape wino{2, 32, 32, 9, 7, 11, 3, 1, 1};
  const std::vector<float> xin(size_t(2 * 32 * 693), 0.5f), win(size_t(32 * 32 * 27), 0.1f);
  std::vector<float> y(xin.size()), res(xin.size(), 1.f);
  REQUIRE(conv3d_fwd_residual(wino, xin.data(), win.data(), nullptr, res.data(), y.data()));
  if (has_avx512_bf16()) {
    const PrecisionScope bf16(Precision::bf16);
    for (bool identity : {false, true}) check_add_same_bits_as_two_ops({2, 32, 9, 7, 11}, 32, 3, 1, identity);
  }
}

// What the allocator holds for one tensor of this shape.
static size_t bytes_of(const Shape& s) {
  const size_t before = allocator_stats().live_bytes;
  const Tensor probe = Tensor::empty(s);
  return allocator_stats().live_bytes - before;
}

TEST_CASE("group_norm_conv3d, upsample_conv3d: the tape keeps the conv's input less than the two ops",
          "[ops][memory]") {
  Rng rng(3);
  const Shape xs{1, 8, 16, 16, 16};
  Tensor x = Tensor::normal(xs, 0, 1, rng).set_requires_grad();
  Tensor w = Tensor::normal({8, 8, 3, 3, 3}, 0, 0.1f, rng).set_requires_grad();
  NormConvOptions o;
  o.groups = 4, o.padding = 1;
  size_t held[2][2];  // [op][fused]: live bytes while the graph of y exists
  for (int fused = 0; fused < 2; ++fused) {
    const size_t before = allocator_stats().live_bytes;
    {
      const Tensor y = fused ? group_norm_conv3d(x, Tensor(), Tensor(), w, Tensor(), o)
                             : conv3d(group_norm_silu(x, 4, Tensor(), Tensor()), w, Tensor(), 1, 1);
      held[0][fused] = allocator_stats().live_bytes - before;
    }
    const Tensor y = fused ? upsample_conv3d(x, w, Tensor(), 1, 1) : conv3d(upsample_nearest2x(x), w, Tensor(), 1, 1);
    held[1][fused] = allocator_stats().live_bytes - before;
  }
  REQUIRE(held[0][0] == held[0][1] + bytes_of(xs));
  REQUIRE(held[1][0] == held[1][1] + bytes_of({1, 8, 32, 32, 32}));
}

TEST_CASE("group_norm_conv3d: errors name the op and the shapes", "[ops][norm][conv3d]") {
  NormConvOptions o;
  o.groups = 4;
  const Tensor x = Tensor::zeros({1, 6, 3, 3, 3}), w = Tensor::zeros({2, 6, 1, 1, 1});
  REQUIRE_THROWS_WITH(group_norm_conv3d(x, Tensor(), Tensor(), w, Tensor(), o),
                      Catch::Contains("group_norm_silu_conv3d") && Catch::Contains("6 channels"));
  o.groups = 3;
  REQUIRE_THROWS_WITH(group_norm_conv3d(x, Tensor(), Tensor(), Tensor::zeros({2, 5, 1, 1, 1}), Tensor(), o),
                      Catch::Contains("(2, 5, 1, 1, 1)"));
  REQUIRE_NOTHROW(group_norm_conv3d(x, Tensor(), Tensor(), w, Tensor(), o));
  REQUIRE_THROWS_WITH(upsample_conv3d(Tensor::zeros({6, 3, 3}), w, Tensor()), Catch::Contains("upsample_conv3d"));
  REQUIRE_THROWS_WITH(upsample_conv3d(x, Tensor::zeros({2, 5, 1, 1, 1}), Tensor()), Catch::Contains("(1, 6, 6, 6, 6)"));
}
