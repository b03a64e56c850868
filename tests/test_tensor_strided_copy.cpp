// Strided copies (tensor/strided_copy.h): Tensor::copy_, to_vector and contiguous() between views
// against an element-by-element reference, over slices, permutations and extent-1 dims, in both
// directions, overlapping views of one storage, and the same bits for 1 and 2 threads.
#include <catch2/catch.hpp>
#include <vector>

#include "tensor/cpu.h"
#include "tensor/ops.h"
#include "tensor/rng.h"
#include "tensor/strided_copy.h"

using namespace genudc;

namespace {

// Every logical index of `shape`, row-major.
std::vector<std::vector<int64_t>> all_indices(const Shape& shape) {
  std::vector<std::vector<int64_t>> out;
  std::vector<int64_t> idx(size_t(shape.rank), 0);
  for (int64_t k = 0; k < shape.numel(); ++k) {
    out.push_back(idx);
    for (int d = shape.rank - 1; d >= 0; --d) {
      if (++idx[size_t(d)] < shape[d]) break;
      idx[size_t(d)] = 0;
    }
  }
  return out;
}

// t[idx] through its strides (Tensor::at takes a braced list).
float elem(const Tensor& t, const std::vector<int64_t>& idx) {
  int64_t off = 0;
  for (size_t d = 0; d < idx.size(); ++d) off += idx[d] * t.strides()[d];
  return t.data()[off];
}

// The views a copy meets: the whole tensor, channel slices (concat at batch > 1), a slice of the
// last dim (rows shorter than the tensor's), a permutation (unit stride lost), a size-1 batch.
std::vector<Tensor> views_of(const Tensor& t) {
  return {t, slice(t, 1, 1, 3), slice(t, 3, 2, 5), permute(t, {0, 3, 2, 1}), slice(slice(t, 0, 1, 2), 2, 0, 3)};
}

}  // namespace

TEST_CASE("strided copy: matches the element-by-element copy over views", "[tensor]") {
  Rng rng(5);
  const Tensor base = Tensor::uniform({3, 4, 5, 6}, -1.0f, 1.0f, rng);
  for (const Tensor& src : views_of(base)) {
    // into a contiguous tensor, then back into a strided view of a fresh buffer of base's layout
    const Tensor c = src.contiguous();
    REQUIRE(c.shape() == src.shape());
    const auto idx = all_indices(src.shape());
    for (size_t k = 0; k < idx.size(); ++k) REQUIRE(c.data()[k] == elem(src, idx[k]));
    Tensor dst_base = Tensor::zeros(base.shape());
    for (Tensor dst : views_of(dst_base)) {
      if (dst.shape() != src.shape()) continue;
      dst_base.fill_(-7.0f);  // src is in (-1, 1): what changed was written
      dst.copy_(src);
      for (const auto& i : idx) REQUIRE(elem(dst, i) == elem(src, i));
      int64_t written = 0;  // and nothing outside the view
      for (float v : dst_base.to_vector()) written += v != -7.0f;
      REQUIRE(written == dst.numel());
    }
  }
}

TEST_CASE("strided copy: coalesces channel slices into long rows", "[tensor]") {
  const Tensor y = Tensor::zeros({2, 6, 4, 4, 4});
  const Tensor part = slice(y, 1, 2, 5);  // (2, 3, 4, 4, 4) of (2, 6, 4, 4, 4)
  const CopyGeom g = coalesce_copy(part.shape(), part.strides(), contiguous_strides(part.shape()));
  REQUIRE(g.rank == 2);
  REQUIRE(g.ext[0] == 2);
  REQUIRE(g.ext[1] == 3 * 64);
  REQUIRE(g.dst[1] == 1);
  REQUIRE(g.src[1] == 1);
}

TEST_CASE("strided copy: overlapping views of one storage copy as if through a temporary", "[tensor]") {
  Tensor t = Tensor::from_vector({1, 10}, {0, 1, 2, 3, 4, 5, 6, 7, 8, 9});
  // every other element from [0, 8) into [1, 9): reads and writes interleave
  Tensor src = make_view(t, Shape{4}, {2, 0, 0, 0, 0}, 0);
  Tensor dst = make_view(t, Shape{4}, {2, 0, 0, 0, 0}, 2);
  dst.copy_(src);
  REQUIRE(t.to_vector() == std::vector<float>{0, 1, 0, 3, 2, 5, 4, 7, 6, 9});
}

TEST_CASE("strided copy: large copies give the same bits for 1 and 2 threads", "[tensor][threads]") {
  Rng rng(9);
  const Tensor x = Tensor::uniform({4, 32, 16, 16, 16}, -1.0f, 1.0f, rng);  // 2M elements, parallel path
  const int threads = num_threads();
  set_num_threads(1);
  const std::vector<float> a = slice(x, 1, 8, 24).contiguous().to_vector(), pa = permute(x, {0, 2, 1, 3, 4}).to_vector();
  set_num_threads(2);
  const std::vector<float> b = slice(x, 1, 8, 24).contiguous().to_vector(), pb = permute(x, {0, 2, 1, 3, 4}).to_vector();
  set_num_threads(threads);
  REQUIRE(a == b);
  REQUIRE(pa == pb);
  REQUIRE(a[0] == x.at({0, 8, 0, 0, 0}));
  REQUIRE(pa[256] == x.at({0, 1, 0, 0, 0}));  // permuted (n, d, c, h, w): c = 1 after the first 16 * 16
}

TEST_CASE("strided add: adds into views as the element-by-element loop does", "[tensor]") {
  Rng rng(6);
  const Tensor base = Tensor::uniform({3, 4, 5, 6}, -1.0f, 1.0f, rng);
  for (const Tensor& src : views_of(base)) {
    const auto idx = all_indices(src.shape());
    Tensor dst_base = Tensor::uniform(base.shape(), -1.0f, 1.0f, rng);
    for (Tensor dst : views_of(dst_base)) {
      if (dst.shape() != src.shape()) continue;
      const std::vector<float> before = dst_base.to_vector();
      std::vector<float> want = before;  // the same additions through flat offsets of dst_base
      for (const auto& i : idx) {
        int64_t off = dst.impl()->offset;
        for (size_t d = 0; d < i.size(); ++d) off += i[d] * dst.strides()[d];
        want[size_t(off)] += elem(src, i);
      }
      strided_add(dst.shape(), dst.data(), dst.strides(), src.data(), src.strides());
      REQUIRE(dst_base.to_vector() == want);
      dst_base.copy_(Tensor::from_vector(base.shape(), before));
    }
  }
}

TEST_CASE("copy: a large contiguous copy, split over threads, copies every element", "[tensor][threads]") {
  Rng rng(12);
  const Tensor x = Tensor::uniform({3, 7, 97, 101}, -1.0f, 1.0f, rng);  // 205,737 floats: a partial last chunk
  const int threads = num_threads();
  for (int t : {1, 2}) {
    set_num_threads(t);
    const Tensor c = x.clone();
    REQUIRE(c.to_vector() == x.to_vector());
  }
  set_num_threads(threads);
}
