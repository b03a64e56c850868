// Reductions (sum, mean, reduce_to_shape) and shape ops (reshape, permute, slice, concat, pad):
// hand-worked forward values, gradient checks against double references, views, determinism.
#include <catch2/catch.hpp>

#include "gradcheck.h"
#include "tensor/cpu.h"
#include "tensor/ops.h"
#include "tensor/ops/reduce_ref.h"

using namespace genudc;
using gc::DVec;

namespace {

Tensor arange(const Shape& s) {
  std::vector<float> v(size_t(s.numel()));
  for (size_t i = 0; i < v.size(); ++i) v[i] = float(i);
  return Tensor::from_vector(s, v);
}

// Flat index <-> multi-index for the double references of the shape ops.
std::vector<int64_t> unflatten(const Shape& s, int64_t i) {
  std::vector<int64_t> idx(size_t(s.rank));
  for (int d = s.rank - 1; d >= 0; --d) idx[size_t(d)] = i % s[d], i /= s[d];
  return idx;
}
int64_t flatten(const Shape& s, const std::vector<int64_t>& idx) {
  int64_t f = 0;
  for (int d = 0; d < s.rank; ++d) f = f * s[d] + idx[size_t(d)];
  return f;
}

// A linear op given by a gather map: out[j] = in[src[j].first][src[j].second] (or `fill` when the
// input index is -1). Its exact backward is the scatter-add of the same map.
using GatherMap = std::vector<std::pair<int, int64_t>>;
gc::OpCase gather_case(const std::string& name, const std::vector<Shape>& ins, const Shape& out, const GatherMap& map,
                       std::function<Tensor(const std::vector<Tensor>&)> op, double fill = 0) {
  gc::OpCase c;
  c.name = name;
  c.inputs = gc::inputs_of(ins);
  c.out_shape = out;
  c.ref_fwd = [map, fill](const std::vector<DVec>& in) {
    DVec y(map.size());
    for (size_t j = 0; j < map.size(); ++j) y[j] = map[j].first < 0 ? fill : in[size_t(map[j].first)][size_t(map[j].second)];
    return y;
  };
  c.ref_bwd = [map](const std::vector<DVec>&, const DVec& g, std::vector<DVec>& gin) {
    for (size_t j = 0; j < map.size(); ++j)
      if (map[j].first >= 0) gin[size_t(map[j].first)][size_t(map[j].second)] += g[j];
  };
  c.op = std::move(op);
  return c;
}

gc::OpCase sum_case(const Shape& in, const std::vector<int>& dims, bool keepdim, bool is_mean) {
  Shape keep = in;
  for (int d : dims) keep[d < 0 ? d + in.rank : d] = 1;
  std::vector<int64_t> out_dims;
  for (int d = 0; d < in.rank; ++d) {
    bool reduced = false;
    for (int r : dims) reduced |= (r < 0 ? r + in.rank : r) == d;
    if (!reduced || keepdim) out_dims.push_back(keep[d]);
  }
  const double mult = is_mean ? double(keep.numel()) / double(in.numel()) : 1.0;
  gc::OpCase c;
  c.name = std::string(is_mean ? "mean" : "sum") + " " + in.str() + (keepdim ? " keepdim" : "");
  c.inputs = gc::inputs_of({in});
  c.out_shape = Shape(out_dims);
  c.ref_fwd = [=](const std::vector<DVec>& x) {
    DVec y(size_t(keep.numel()));
    sum_fwd_ref(in, keep, x[0].data(), y.data());
    for (double& v : y) v *= mult;
    return y;
  };
  c.ref_bwd = [=](const std::vector<DVec>&, const DVec& g, std::vector<DVec>& gin) {
    DVec gm = g;
    for (double& v : gm) v *= mult;
    sum_bwd_ref(in, keep, gm.data(), gin[0].data());
  };
  c.op = [dims, keepdim, is_mean](const std::vector<Tensor>& x) {
    return is_mean ? mean(x[0], dims, keepdim) : sum(x[0], dims, keepdim);
  };
  return c;
}

}  // namespace

TEST_CASE("sum/mean: hand-worked values", "[ops][reduce]") {
  const Tensor x = arange({2, 3, 2});  // x[n, c, w] = 6n + 2c + w
  REQUIRE(sum(x).shape() == Shape{});
  REQUIRE(sum(x).item() == 66.0f);
  REQUIRE(mean(x).item() == 5.5f);
  REQUIRE(sum(x, {1}).to_vector() == std::vector<float>{0 + 2 + 4, 1 + 3 + 5, 6 + 8 + 10, 7 + 9 + 11});
  REQUIRE(sum(x, {0, 2}, true).shape() == Shape{1, 3, 1});
  REQUIRE(sum(x, {0, 2}, true).to_vector() == std::vector<float>{0 + 1 + 6 + 7, 2 + 3 + 8 + 9, 4 + 5 + 10 + 11});
  REQUIRE(mean(x, {-1}).to_vector() == std::vector<float>{0.5f, 2.5f, 4.5f, 6.5f, 8.5f, 10.5f});
  REQUIRE(sum(x, {0}).to_vector() == std::vector<float>{6, 8, 10, 12, 14, 16});
  REQUIRE_THROWS_WITH(sum(x, {3}), Catch::Contains("dim 3"));
  REQUIRE_THROWS_WITH(sum(x, {1, -2}), Catch::Contains("repeated"));
  // reduce_to_shape: per-channel bias gradient and a missing leading dim
  REQUIRE(reduce_to_shape(x, Shape{1, 3, 1}).to_vector() == sum(x, {0, 2}, true).to_vector());
  REQUIRE(reduce_to_shape(x, Shape{2}).to_vector() == std::vector<float>{0 + 2 + 4 + 6 + 8 + 10, 1 + 3 + 5 + 7 + 9 + 11});
  REQUIRE_THROWS_WITH(reduce_to_shape(x, Shape{3, 3}), Catch::Contains("(2, 3, 2)"));
}

TEST_CASE("sum/mean: gradient checks over dims and keepdim", "[ops][reduce][grad]") {
  const Shape s{2, 6, 3, 5, 6};
  for (bool is_mean : {false, true}) {
    REQUIRE_GRADCHECK(sum_case(s, {0, 1, 2, 3, 4}, false, is_mean));
    REQUIRE_GRADCHECK(sum_case(s, {0, 2, 3, 4}, true, is_mean));   // per-channel (bias gradient)
    REQUIRE_GRADCHECK(sum_case(s, {2, 3, 4}, false, is_mean));     // per-(N, C)
    REQUIRE_GRADCHECK(sum_case(s, {1}, true, is_mean));            // over channels: strided rows
    REQUIRE_GRADCHECK(sum_case(s, {-1, 1}, false, is_mean));       // mixed runs
    REQUIRE_GRADCHECK(sum_case(Shape{5, 3}, {0}, false, is_mean));
  }
  // the op form without dims: a scalar
  gc::OpCase c = sum_case(Shape{3, 5, 6}, {0, 1, 2}, false, true);
  c.op = [](const std::vector<Tensor>& x) { return mean(x[0]); };
  REQUIRE_GRADCHECK(c);
}

TEST_CASE("sum: same bits for 1 and 2 threads, accurate on large inputs", "[ops][reduce]") {
  Rng rng(3);
  const Tensor x = Tensor::uniform({4, 16, 32, 32, 32}, 0.0f, 1.0f, rng);  // 2M elements
  const int threads = num_threads();
  set_num_threads(1);
  const float s1 = sum(x).item();
  const std::vector<float> c1 = sum(x, {0, 2, 3, 4}).to_vector(), r1 = sum(x, {1}).to_vector();
  set_num_threads(2);
  const float s2 = sum(x).item();
  const std::vector<float> c2 = sum(x, {0, 2, 3, 4}).to_vector(), r2 = sum(x, {1}).to_vector();
  set_num_threads(threads);
  REQUIRE(s1 == s2);
  REQUIRE(c1 == c2);
  REQUIRE(r1 == r2);
  double ref = 0;
  for (float v : x.to_vector()) ref += v;
  REQUIRE(double(s1) == Approx(ref).epsilon(1e-7));  // double accumulation: no float drift
}

TEST_CASE("reshape/permute/slice: views sharing storage, hand-worked values", "[ops][shape]") {
  Tensor x = arange({2, 3, 4});
  Tensor r = reshape(x, {6, -1});
  REQUIRE(r.shape() == Shape{6, 4});
  REQUIRE(r.data() == x.data());  // a view
  Tensor p = permute(x, {2, 0, 1});
  REQUIRE(p.shape() == Shape{4, 2, 3});
  REQUIRE(p.at({3, 1, 2}) == x.at({1, 2, 3}));
  REQUIRE(p.data() == x.data());
  Tensor s = slice(x, 1, 1, 3);
  REQUIRE(s.shape() == Shape{2, 2, 4});
  REQUIRE(s.at({1, 0, 2}) == x.at({1, 1, 2}));
  REQUIRE(s.to_vector() == std::vector<float>{4, 5, 6, 7, 8, 9, 10, 11, 16, 17, 18, 19, 20, 21, 22, 23});
  // reshape of a non-contiguous view copies
  Tensor pr = reshape(p, {-1});
  REQUIRE(pr.to_vector() == p.to_vector());
  REQUIRE(pr.data() != x.data());
  REQUIRE_THROWS_WITH(reshape(x, {5, -1}), Catch::Contains("(2, 3, 4)"));
  REQUIRE_THROWS_WITH(reshape(x, {7, 4}), Catch::Contains("(7, 4)"));
  REQUIRE_THROWS_WITH(permute(x, {0, 0, 1}), Catch::Contains("repeated"));
  REQUIRE_THROWS_WITH(slice(x, 2, 3, 5), Catch::Contains("(2, 3, 4)"));
}

TEST_CASE("concat/pad: hand-worked values and errors", "[ops][shape]") {
  const Tensor a = Tensor::from_vector({1, 2, 2}, {1, 2, 3, 4}), b = Tensor::from_vector({1, 1, 2}, {5, 6});
  const Tensor c = concat({a, b}, 1);
  REQUIRE(c.shape() == Shape{1, 3, 2});
  REQUIRE(c.to_vector() == std::vector<float>{1, 2, 3, 4, 5, 6});
  REQUIRE(concat({a, a}, -1).to_vector() == std::vector<float>{1, 2, 1, 2, 3, 4, 3, 4});
  REQUIRE_THROWS_WITH(concat({a, b}, 2), Catch::Contains("(1, 2, 2)") && Catch::Contains("(1, 1, 2)"));
  const Tensor p = pad(Tensor::from_vector({2, 2}, {1, 2, 3, 4}), {1, 0, 0, 2}, -1.0f);
  REQUIRE(p.shape() == Shape{3, 4});
  REQUIRE(p.to_vector() == std::vector<float>{-1, -1, -1, -1, 1, 2, -1, -1, 3, 4, -1, -1});
  REQUIRE_THROWS_WITH(pad(a, {1, 1}), Catch::Contains("2 per dim"));
}

TEST_CASE("reshape/permute/slice: gradient checks", "[ops][shape][grad]") {
  const Shape s{2, 6, 3, 5, 3};
  // reshape is the identity map on flat indices
  GatherMap id;
  for (int64_t j = 0; j < s.numel(); ++j) id.push_back({0, j});
  REQUIRE_GRADCHECK(gather_case("reshape", {s}, Shape{12, 45}, id,
                                [](const std::vector<Tensor>& x) { return reshape(x[0], {12, -1}); }));
  // permute (0, 2, 3, 4, 1): the channels-last layout
  const std::vector<int> order = {0, 2, 3, 4, 1};
  Shape ps;
  ps.rank = 5;
  for (int i = 0; i < 5; ++i) ps[i] = s[order[size_t(i)]];
  GatherMap pm;
  for (int64_t j = 0; j < ps.numel(); ++j) {
    const std::vector<int64_t> oi = unflatten(ps, j);
    std::vector<int64_t> ii(5);
    for (int i = 0; i < 5; ++i) ii[size_t(order[size_t(i)])] = oi[size_t(i)];
    pm.push_back({0, flatten(s, ii)});
  }
  REQUIRE_GRADCHECK(gather_case("permute", {s}, ps, pm,
                                [order](const std::vector<Tensor>& x) { return permute(x[0], order); }));
  // permute then reshape (non-contiguous reshape copies, gradient flows through the copy)
  REQUIRE_GRADCHECK(gather_case("permute+reshape", {s}, Shape{ps.numel()}, pm, [order](const std::vector<Tensor>& x) {
    return reshape(permute(x[0], order), {-1});
  }));
  // slice dim 3 [1, 4)
  Shape ss = s;
  ss[3] = 3;
  GatherMap sm;
  for (int64_t j = 0; j < ss.numel(); ++j) {
    std::vector<int64_t> idx = unflatten(ss, j);
    idx[3] += 1;
    sm.push_back({0, flatten(s, idx)});
  }
  REQUIRE_GRADCHECK(gather_case("slice", {s}, ss, sm, [](const std::vector<Tensor>& x) { return slice(x[0], 3, 1, 4); }));
}

TEST_CASE("concat/pad: gradient checks", "[ops][shape][grad]") {
  // concat of U-Net skips along channels: (2, 6, 3, 5, 3) and (2, 3, 3, 5, 3)
  const Shape a{2, 6, 3, 5, 3}, b{2, 3, 3, 5, 3}, out{2, 9, 3, 5, 3};
  GatherMap cm;
  for (int64_t j = 0; j < out.numel(); ++j) {
    std::vector<int64_t> idx = unflatten(out, j);
    if (idx[1] < 6) {
      cm.push_back({0, flatten(a, idx)});
    } else {
      idx[1] -= 6;
      cm.push_back({1, flatten(b, idx)});
    }
  }
  REQUIRE_GRADCHECK(gather_case("concat", {a, b}, out, cm, [](const std::vector<Tensor>& x) { return concat(x, 1); }));
  // pad (2, 6, 3, 5, 3) by (0,0, 0,0, 1,1, 0,2, 1,0) with value 0.5
  const std::vector<int64_t> pads = {0, 0, 0, 0, 1, 1, 0, 2, 1, 0};
  Shape po = a;
  for (int i = 0; i < 5; ++i) po[i] += pads[size_t(2 * i)] + pads[size_t(2 * i + 1)];
  GatherMap pm;
  for (int64_t j = 0; j < po.numel(); ++j) {
    std::vector<int64_t> idx = unflatten(po, j);
    bool inside = true;
    for (int i = 0; i < 5; ++i) {
      idx[size_t(i)] -= pads[size_t(2 * i)];
      inside = inside && idx[size_t(i)] >= 0 && idx[size_t(i)] < a[i];
    }
    pm.push_back(inside ? std::make_pair(0, flatten(a, idx)) : std::make_pair(-1, int64_t(0)));
  }
  REQUIRE_GRADCHECK(gather_case("pad", {a}, po, pm, [pads](const std::vector<Tensor>& x) { return pad(x[0], pads, 0.5f); },
                                0.5));
}

TEST_CASE("slice: several slices of one tensor add their gradients, views and overlaps included", "[ops][shape][grad]") {
  // the q, k, v channel slices of one qkv (N, 3C, ...) at batch 2, a slice overlapping two of them,
  // and one whose gradient arrives as a strided view (through permute)
  Rng rng(11);
  Tensor x = Tensor::uniform({2, 6, 3, 4}, -1.0f, 1.0f, rng).set_requires_grad(true);
  const Tensor a = Tensor::uniform({2, 2, 3, 4}, -1.0f, 1.0f, rng), b = Tensor::uniform({2, 2, 3, 4}, -1.0f, 1.0f, rng);
  const Tensor c = Tensor::uniform({2, 4, 3, 4}, -1.0f, 1.0f, rng), p = Tensor::uniform({2, 3, 2, 4}, -1.0f, 1.0f, rng);
  Tensor loss = add(add(sum(mul(slice(x, 1, 0, 2), a)), sum(mul(slice(x, 1, 4, 6), b))),
                    add(sum(mul(slice(x, 1, 1, 5), c)), sum(mul(permute(slice(x, 1, 2, 4), {0, 2, 1, 3}), p))));
  loss.backward();
  const std::vector<float> g = x.grad().to_vector();
  for (int n = 0; n < 2; ++n)
    for (int ch = 0; ch < 6; ++ch)
      for (int h = 0; h < 3; ++h)
        for (int w = 0; w < 4; ++w) {
          double want = 0.0;  // the sum of the weights each slice puts on x[n][ch][h][w]
          if (ch < 2) want += a.at({n, ch, h, w});
          if (ch >= 4) want += b.at({n, ch - 4, h, w});
          if (ch >= 1 && ch < 5) want += c.at({n, ch - 1, h, w});
          if (ch >= 2 && ch < 4) want += p.at({n, h, ch - 2, w});
          REQUIRE(g[size_t(((n * 6 + ch) * 3 + h) * 4 + w)] == Approx(want).margin(1e-6));
        }
}
