// Shape ops: reshape, permute and slice are views (no copy) when they can be; concat and pad copy.
// Backward of each is the inverse movement of the gradient.
#include <stdexcept>

#include "../autograd.h"
#include "../ops.h"
#include "../profiler.h"
#include "../strided_copy.h"
#include "internal.h"

namespace genudc {

Tensor reshape(const Tensor& a, const std::vector<int64_t>& shape) {
  const profiler::OpScope prof("reshape");
  std::vector<int64_t> dims = shape;
  int infer = -1;
  int64_t known = 1;
  for (size_t i = 0; i < dims.size(); ++i) {
    if (dims[i] == -1) {
      if (infer >= 0) throw std::invalid_argument("reshape: more than one -1 for " + a.shape().str());
      infer = int(i);
    } else if (dims[i] < 0) {
      throw std::invalid_argument("reshape: negative extent " + std::to_string(dims[i]) + " for " + a.shape().str());
    } else {
      known *= dims[i];
    }
  }
  if (infer >= 0) {
    if (known == 0 || a.numel() % known != 0)
      throw std::invalid_argument("reshape: cannot infer -1 for " + a.shape().str());
    dims[size_t(infer)] = a.numel() / known;
  }
  const Shape to(dims);
  if (to.numel() != a.numel()) throw_shape_error("reshape", a.shape(), to);
  const Tensor ac = a.contiguous();  // records its own node when a copy was needed
  Tensor y = make_view(ac, to, contiguous_strides(to), ac.impl()->offset);
  if (needs_grad({&ac})) {
    const std::vector<int64_t> back = a.shape().vec();
    record(y, "reshape", {ac}, [ac = GradRef(ac), back](const Tensor& g) { accumulate_grad(ac, reshape(g, back)); });
  }
  return y;
}

Tensor permute(const Tensor& a, const std::vector<int>& order) {
  const profiler::OpScope prof("permute");
  const int r = a.dim();
  if (int(order.size()) != r)
    throw std::invalid_argument("permute: " + std::to_string(order.size()) + " dims for shape " + a.shape().str());
  std::vector<int> inverse(size_t(r), -1);
  Shape s;
  s.rank = r;
  std::array<int64_t, kMaxRank> st{};
  for (int i = 0; i < r; ++i) {
    const int d = normalize_dim("permute", order[size_t(i)], r);
    if (inverse[size_t(d)] >= 0) throw std::invalid_argument("permute: dim " + std::to_string(d) + " repeated");
    inverse[size_t(d)] = i;
    s[i] = a.shape()[d];
    st[size_t(i)] = a.strides()[size_t(d)];
  }
  Tensor y = make_view(a, s, st, a.impl()->offset);
  if (needs_grad({&a}))
    record(y, "permute", {a}, [a = GradRef(a), inverse](const Tensor& g) { accumulate_grad(a, permute(g, inverse)); });
  return y;
}

// The view a[..., start:end, ...] along dim d (no autograd, bounds checked by the caller).
static Tensor slice_view(const Tensor& a, int d, int64_t start, int64_t end) {
  Shape s = a.shape();
  s[d] = end - start;
  return make_view(a, s, a.strides(), a.impl()->offset + start * a.strides()[size_t(d)]);
}

Tensor slice(const Tensor& a, int dim, int64_t start, int64_t end) {
  const profiler::OpScope prof("slice");
  const int d = normalize_dim("slice", dim, a.dim());
  if (start < 0 || end > a.size(d) || start > end)
    throw std::invalid_argument("slice: [" + std::to_string(start) + ", " + std::to_string(end) + ") of dim " +
                                std::to_string(d) + " of shape " + a.shape().str());
  Tensor y = slice_view(a, d, start, end);
  if (needs_grad({&a}))
    record(y, "slice", {a}, [a = GradRef(a), d, start, end](const Tensor& g) {
      Tensor& acc = a.impl()->grad;  // contiguous (accumulate_grad keeps it so), g's own storage
      if (acc.defined()) {  // another slice's gradient came first (q, k, v of one qkv): add into ours only
        Tensor part = slice_view(acc, d, start, end);
        strided_add(part.shape(), part.data(), part.strides(), g.data(), g.strides());
        profiler::add_float_traffic(3.0 * double(g.numel()));
        return;
      }
      Tensor ga = Tensor::zeros(a.shape());
      slice_view(ga, d, start, end).copy_(g);
      accumulate_grad(a, ga);
    });
  return y;
}

static std::vector<GradRef> grad_refs(const std::vector<Tensor>& ts) {
  std::vector<GradRef> out;
  for (const Tensor& t : ts) out.emplace_back(t);
  return out;
}

Tensor concat(const std::vector<Tensor>& parts, int dim) {
  const profiler::OpScope prof("concat");
  if (parts.empty()) throw std::invalid_argument("concat: no tensors");
  const Shape& first = parts[0].shape();
  const int d = normalize_dim("concat", dim, first.rank);
  Shape s = first;
  s[d] = 0;
  for (const Tensor& p : parts) {
    Shape a = p.shape(), b = first;
    if (a.rank != b.rank) throw_shape_error("concat", first, p.shape());
    a[d] = b[d] = 0;
    if (a != b) throw_shape_error("concat", first, p.shape());
    s[d] += p.size(d);
  }
  Tensor y = Tensor::empty(s);
  int64_t at = 0;
  for (const Tensor& p : parts) {
    slice_view(y, d, at, at + p.size(d)).copy_(p);
    at += p.size(d);
  }
  if (needs_grad(parts))
    record(y, "concat", parts, [refs = grad_refs(parts), d](const Tensor& g) {
      int64_t at = 0;
      for (const GradRef& p : refs) {
        if (p.requires_grad()) accumulate_grad(p, slice_view(g, d, at, at + p.shape()[d]));
        at += p.shape()[d];
      }
    });
  return y;
}

Tensor pad(const Tensor& a, const std::vector<int64_t>& pads, float value) {
  const profiler::OpScope prof("pad");
  const int r = a.dim();
  if (int(pads.size()) != 2 * r)
    throw std::invalid_argument("pad: " + std::to_string(pads.size()) + " pad entries for shape " + a.shape().str() +
                                " (need 2 per dim)");
  Shape s = a.shape();
  for (int i = 0; i < r; ++i) {
    if (pads[size_t(2 * i)] < 0 || pads[size_t(2 * i + 1)] < 0)
      throw std::invalid_argument("pad: negative padding for shape " + a.shape().str());
    s[i] += pads[size_t(2 * i)] + pads[size_t(2 * i + 1)];
  }
  // interior view of a padded tensor `t`: offset by the leading pads, a's extents
  auto interior = [pads, in = a.shape()](const Tensor& t) {
    int64_t off = t.impl()->offset;
    for (int i = 0; i < in.rank; ++i) off += pads[size_t(2 * i)] * t.strides()[size_t(i)];
    return make_view(t, in, t.strides(), off);
  };
  Tensor y = Tensor::full(s, value);
  interior(y).copy_(a);
  if (needs_grad({&a}))
    record(y, "pad", {a}, [a = GradRef(a), interior](const Tensor& g) { accumulate_grad(a, interior(g)); });
  return y;
}

}  // namespace genudc
