// Reductions: sum and mean over all elements or over given dims, and reduce_to_shape (the backward
// of broadcasting). Deterministic: every output is summed by one thread in a fixed order; a full sum
// uses fixed chunks combined in order. Accumulation is in double.
#include <algorithm>
#include <stdexcept>
#include <vector>

#include "../autograd.h"
#include "../ops.h"
#include "../profiler.h"
#include "internal.h"

namespace genudc {

int normalize_dim(const char* op, int dim, int rank) {
  const int d = dim < 0 ? dim + rank : dim;
  if (d < 0 || d >= rank)
    throw std::invalid_argument(std::string(op) + ": dim " + std::to_string(dim) + " out of range for rank " +
                                std::to_string(rank));
  return d;
}

// x (contiguous, shape `in`) summed into y of shape `keep` (keepdim form) and scaled by `mult`.
// Dims are coalesced into runs of kept / reduced extents; the last run decides the inner loop.
static void sum_kernel(const Shape& in, const Shape& keep, const float* x, float* y, double mult) {
  // coalesced extents and whether each is reduced
  std::vector<int64_t> ext;
  std::vector<bool> red;
  for (int d = 0; d < in.rank; ++d) {
    if (in[d] == 1) continue;
    const bool r = keep[d] == 1;
    if (!ext.empty() && red.back() == r) {
      ext.back() *= in[d];
    } else {
      ext.push_back(in[d]);
      red.push_back(r);
    }
  }
  const int64_t n_out = keep.numel();
  profiler::add_float_traffic(double(in.numel() + n_out));
  if (ext.empty() || std::none_of(red.begin(), red.end(), [](bool r) { return r; })) {  // nothing reduced
    for (int64_t i = 0; i < n_out; ++i) y[i] = float(double(x[i]) * mult);
    return;
  }
  const int r = int(ext.size());
  std::vector<int64_t> stride(static_cast<size_t>(r));
  for (int64_t d = r - 1, acc = 1; d >= 0; --d) stride[size_t(d)] = acc, acc *= ext[size_t(d)];
  std::vector<int> kept_dims, red_dims;
  for (int d = 0; d < r; ++d) (red[size_t(d)] ? red_dims : kept_dims).push_back(d);
  int64_t n_red = 1;
  for (int d : red_dims) n_red *= ext[size_t(d)];

  if (n_out == 1) {  // full reduction: x is one run
    y[0] = float(deterministic_sum(x, in.numel()) * mult);
    return;
  }
  const bool inner_reduced = red.back();
  const int64_t inner = ext.back();
  // outputs: the kept dims, except the inner run when it is kept (then it is the vector loop)
  std::vector<int> outer_dims = kept_dims;
  if (!inner_reduced) outer_dims.pop_back();
  std::vector<int> loop_dims = red_dims;  // dims walked per output, except an inner reduced run
  if (inner_reduced) loop_dims.pop_back();
  int64_t n_outer = 1, n_loop = 1;
  for (int d : outer_dims) n_outer *= ext[size_t(d)];
  for (int d : loop_dims) n_loop *= ext[size_t(d)];
  auto offset_of = [&](const std::vector<int>& dims, int64_t flat) {
    int64_t off = 0;
    for (int k = int(dims.size()) - 1; k >= 0; --k) {
      const int64_t e = ext[size_t(dims[size_t(k)])];
      off += (flat % e) * stride[size_t(dims[size_t(k)])];
      flat /= e;
    }
    return off;
  };
  const int64_t work = in.numel();
#pragma omp parallel for schedule(static) if (work > kParallelGrain && n_outer > 1)
  for (int64_t o = 0; o < n_outer; ++o) {
    const int64_t base = offset_of(outer_dims, o);
    if (inner_reduced) {  // y[o] = sum over loop dims of a contiguous run
      double s = 0;
      for (int64_t l = 0; l < n_loop; ++l) {
        const float* p = x + base + offset_of(loop_dims, l);
#pragma omp simd reduction(+ : s)
        for (int64_t i = 0; i < inner; ++i) s += p[i];
      }
      y[o] = float(s * mult);
    } else {  // y[o, 0:inner] = sum over loop dims of rows
      std::vector<double> acc(size_t(inner), 0.0);
      for (int64_t l = 0; l < n_loop; ++l) {
        const float* p = x + base + offset_of(loop_dims, l);
#pragma omp simd
        for (int64_t i = 0; i < inner; ++i) acc[size_t(i)] += p[i];
      }
      for (int64_t i = 0; i < inner; ++i) y[o * inner + i] = float(acc[size_t(i)] * mult);
    }
  }
}

// keepdim shape of reducing `dims` of `in` (dims normalised, duplicates rejected).
static Shape keep_shape(const char* op, const Shape& in, const std::vector<int>& dims) {
  Shape keep = in;
  std::vector<bool> seen(size_t(in.rank), false);
  for (int dim : dims) {
    const int d = normalize_dim(op, dim, in.rank);
    if (seen[size_t(d)]) throw std::invalid_argument(std::string(op) + ": dim " + std::to_string(dim) + " repeated");
    seen[size_t(d)] = true;
    keep[d] = 1;
  }
  return keep;
}

static Shape squeeze(const Shape& in, const std::vector<int>& dims) {
  std::vector<bool> drop(size_t(in.rank), false);
  for (int dim : dims) drop[size_t(dim < 0 ? dim + in.rank : dim)] = true;
  std::vector<int64_t> out;
  for (int d = 0; d < in.rank; ++d)
    if (!drop[size_t(d)]) out.push_back(in[d]);
  return Shape(out);
}

static Tensor reduce_impl(const char* op, const Tensor& a, const std::vector<int>& dims, bool keepdim, bool is_mean) {
  const profiler::OpScope prof(op);
  const Shape keep = keep_shape(op, a.shape(), dims);
  const int64_t count = keep.numel() ? a.numel() / keep.numel() : 0;
  const double mult = is_mean ? 1.0 / double(count) : 1.0;
  const Tensor ac = a.contiguous();
  Tensor y = Tensor::empty(keepdim ? keep : squeeze(a.shape(), dims));
  sum_kernel(ac.shape(), keep, ac.data(), y.data(), mult);
  if (needs_grad({&a}))
    record(y, op, {a}, [a = GradRef(a), keep, mult](const Tensor& g) {
      Tensor gk = reshape(g, keep.vec());
      if (mult != 1.0) gk = scale(gk, float(mult));
      accumulate_grad(a, expand_to(gk, a.shape()));
    });
  return y;
}

static std::vector<int> all_dims(const Tensor& a) {
  std::vector<int> d(size_t(a.dim()));
  for (int i = 0; i < a.dim(); ++i) d[size_t(i)] = i;
  return d;
}

Tensor sum(const Tensor& a) { return reduce_impl("sum", a, all_dims(a), false, false); }
Tensor mean(const Tensor& a) { return reduce_impl("mean", a, all_dims(a), false, true); }
Tensor sum(const Tensor& a, const std::vector<int>& dims, bool keepdim) {
  return reduce_impl("sum", a, dims, keepdim, false);
}
Tensor mean(const Tensor& a, const std::vector<int>& dims, bool keepdim) {
  return reduce_impl("mean", a, dims, keepdim, true);
}

Tensor reduce_to_shape(const Tensor& g, const Shape& shape) {
  if (g.shape() == shape) return g;
  const Shape& gs = g.shape();
  const int lead = gs.rank - shape.rank;
  if (lead < 0) throw_shape_error("reduce_to_shape", gs, shape);
  // keepdim shape in g's rank: leading dims and broadcast dims become 1
  Shape keep = gs;
  for (int d = 0; d < gs.rank; ++d) {
    if (d < lead) {
      keep[d] = 1;
    } else if (shape[d - lead] == 1) {
      keep[d] = 1;
    } else if (shape[d - lead] != gs[d]) {
      throw_shape_error("reduce_to_shape", gs, shape);
    }
  }
  NoGradGuard no_grad;
  const Tensor gc = g.contiguous();
  Tensor out = Tensor::empty(shape);
  sum_kernel(gc.shape(), keep, gc.data(), out.data(), 1.0);
  return out;
}

}  // namespace genudc
