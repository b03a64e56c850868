#include "tensor.h"

#include <algorithm>
#include <cstring>
#include <sstream>
#include <stdexcept>

#include "autograd.h"
#include "kernels/normal.h"
#include "profiler.h"
#include "rng.h"
#include "storage.h"
#include "strided_copy.h"

namespace genudc {

// ---------------------------------------------------------------- Shape

Shape::Shape(std::initializer_list<int64_t> dims) : Shape(std::vector<int64_t>(dims)) {}

Shape::Shape(const std::vector<int64_t>& dims) {
  if (dims.size() > size_t(kMaxRank))
    throw std::invalid_argument("Shape: rank " + std::to_string(dims.size()) + " > 5");
  rank = int(dims.size());
  for (int i = 0; i < rank; ++i) {
    if (dims[i] < 0) throw std::invalid_argument("Shape: negative extent " + std::to_string(dims[i]));
    d[i] = dims[i];
  }
}

int64_t Shape::numel() const {
  int64_t n = 1;
  for (int i = 0; i < rank; ++i) n *= d[i];
  return n;
}

bool Shape::operator==(const Shape& o) const {
  if (rank != o.rank) return false;
  for (int i = 0; i < rank; ++i)
    if (d[i] != o.d[i]) return false;
  return true;
}

std::string Shape::str() const {
  std::ostringstream os;
  os << "(";
  for (int i = 0; i < rank; ++i) os << (i ? ", " : "") << d[i];
  os << ")";
  return os.str();
}

void throw_shape_error(const std::string& what, const Shape& a, const Shape& b) {
  throw std::invalid_argument(what + ": shapes " + a.str() + " and " + b.str() + " do not match");
}

void check_same_shape(const std::string& what, const Shape& a, const Shape& b) {
  if (a != b) throw_shape_error(what, a, b);
}

std::array<int64_t, kMaxRank> contiguous_strides(const Shape& shape) {
  std::array<int64_t, kMaxRank> s{};
  int64_t acc = 1;
  for (int i = shape.rank - 1; i >= 0; --i) {
    s[i] = acc;
    acc *= shape[i];
  }
  return s;
}

// ---------------------------------------------------------------- creation

static const TensorImpl& checked(const std::shared_ptr<TensorImpl>& p) {
  if (!p) throw std::logic_error("use of an undefined Tensor");
  return *p;
}

Tensor Tensor::empty(const Shape& shape) {
  auto impl = std::make_shared<TensorImpl>();
  impl->storage = allocate_storage(size_t(shape.numel()));
  impl->shape = shape;
  impl->strides = contiguous_strides(shape);
  return Tensor(impl);
}

Tensor Tensor::zeros(const Shape& shape) { return full(shape, 0.0f); }
Tensor Tensor::ones(const Shape& shape) { return full(shape, 1.0f); }

Tensor Tensor::full(const Shape& shape, float value) {
  Tensor t = empty(shape);
  t.fill_(value);
  return t;
}

Tensor Tensor::from_vector(const Shape& shape, const std::vector<float>& values) {
  if (int64_t(values.size()) != shape.numel())
    throw std::invalid_argument("Tensor::from_vector: " + std::to_string(values.size()) +
                                " values for shape " + shape.str());
  Tensor t = empty(shape);
  if (!values.empty()) std::memcpy(t.data(), values.data(), values.size() * sizeof(float));
  return t;
}

Tensor Tensor::scalar(float value) { return full(Shape{}, value); }

Tensor Tensor::uniform(const Shape& shape, float lo, float hi, Rng& rng) {
  Tensor t = empty(shape);
  float* p = t.data();
  for (int64_t i = 0; i < t.numel(); ++i) p[i] = rng.uniform(lo, hi);
  return t;
}

Tensor Tensor::normal(const Shape& shape, float mean, float stddev, Rng& rng) {
  Tensor t = empty(shape);
  normal_fill(t.data(), t.numel(), rng.next_u64(), mean, stddev);
  return t;
}

// ---------------------------------------------------------------- metadata

const Shape& Tensor::shape() const { return checked(impl_).shape; }

int64_t Tensor::size(int d) const {
  const Shape& s = shape();
  const int i = d < 0 ? d + s.rank : d;
  if (i < 0 || i >= s.rank)
    throw std::out_of_range("Tensor::size: dim " + std::to_string(d) + " of shape " + s.str());
  return s[i];
}

const std::array<int64_t, kMaxRank>& Tensor::strides() const { return checked(impl_).strides; }

bool Tensor::is_contiguous() const {
  const auto& impl = checked(impl_);
  int64_t acc = 1;
  for (int i = impl.shape.rank - 1; i >= 0; --i) {
    if (impl.shape[i] != 1 && impl.strides[i] != acc) return false;
    acc *= impl.shape[i];
  }
  return true;
}

std::string Tensor::str() const {
  if (!defined()) return "Tensor(undefined)";
  std::ostringstream os;
  os << "Tensor" << shape().str() << " [";
  const std::vector<float> v = to_vector();
  for (size_t i = 0; i < v.size() && i < 8; ++i) os << (i ? ", " : "") << v[i];
  if (v.size() > 8) os << ", ...";
  os << "]";
  return os.str();
}

// ---------------------------------------------------------------- data access

// The storage of a tensor whose values are alive (see class Tensor: an op output's values go with its
// last handle, and only the tape can still reach it then).
static Storage& values(const TensorImpl& impl) {
  if (!impl.storage)
    throw std::logic_error("Tensor: the values of this op output were freed with its last handle (a backward "
                           "function that needs them must keep a Tensor)");
  return *impl.storage;
}

float* Tensor::data() {
  const auto& impl = checked(impl_);
  return values(impl).data + impl.offset;
}

const float* Tensor::data() const {
  const auto& impl = checked(impl_);
  return values(impl).data + impl.offset;
}

float Tensor::item() const {
  if (numel() != 1) throw std::invalid_argument("Tensor::item: tensor of shape " + shape().str());
  return *data();
}

float Tensor::at(std::initializer_list<int64_t> idx) const {
  const auto& impl = checked(impl_);
  if (int(idx.size()) != impl.shape.rank)
    throw std::invalid_argument("Tensor::at: " + std::to_string(idx.size()) + " indices for shape " +
                                impl.shape.str());
  int64_t off = 0;
  int i = 0;
  for (int64_t v : idx) {
    if (v < 0 || v >= impl.shape[i])
      throw std::out_of_range("Tensor::at: index " + std::to_string(v) + " in dim " + std::to_string(i) +
                              " of shape " + impl.shape.str());
    off += v * impl.strides[i++];
  }
  return data()[off];
}

// Calls f(offset) for every element of a strided geometry in logical (row-major) order.
template <class F>
static void for_each_offset(const Shape& shape, const std::array<int64_t, kMaxRank>& strides, F&& f) {
  const int64_t n = shape.numel();
  if (n == 0) return;
  std::array<int64_t, kMaxRank> idx{};
  int64_t off = 0;
  for (int64_t k = 0; k < n; ++k) {
    f(off);
    for (int d = shape.rank - 1; d >= 0; --d) {
      if (++idx[d] < shape[d]) {
        off += strides[d];
        break;
      }
      off -= strides[d] * (shape[d] - 1);
      idx[d] = 0;
    }
  }
}

std::vector<float> Tensor::to_vector() const {
  std::vector<float> out(static_cast<size_t>(numel()));
  if (is_contiguous()) {
    if (!out.empty()) std::memcpy(out.data(), data(), out.size() * sizeof(float));
    return out;
  }
  strided_copy(shape(), out.data(), contiguous_strides(shape()), data(), strides());
  return out;
}

// ---------------------------------------------------------------- copies and views

Tensor make_view(const Tensor& base, const Shape& shape, const std::array<int64_t, kMaxRank>& strides,
                 int64_t offset) {
  auto impl = std::make_shared<TensorImpl>();
  impl->storage = checked(base.impl_ptr()).storage;
  impl->shape = shape;
  impl->strides = strides;
  impl->offset = offset;
  return Tensor(impl);
}

Tensor Tensor::clone() const {
  Tensor out = empty(shape());
  out.copy_(*this);
  return out;
}

Tensor Tensor::contiguous() const {
  if (is_contiguous()) return *this;
  const profiler::OpScope prof("contiguous");
  Tensor out = clone();
  if (needs_grad({this})) {
    // The gradient of a strided copy is the same values laid out contiguously; accumulate_grad
    // handles the shape, the layout of the input's .grad is always contiguous.
    record(out, "contiguous", {*this}, [in = GradRef(*this)](const Tensor& g) { accumulate_grad(in, g); });
  }
  return out;
}

Tensor Tensor::detach() const {
  const auto& impl = checked(impl_);
  return make_view(*this, impl.shape, impl.strides, impl.offset);
}

void Tensor::copy_(const Tensor& src) {
  check_same_shape("Tensor::copy_", shape(), src.shape());
  float* dst = data();
  profiler::add_float_traffic(2.0 * double(numel()));
  if (is_contiguous() && src.is_contiguous()) {
    const int64_t n = numel();
    if (n > (1 << 17) && impl_->storage != src.impl()->storage) {  // a large copy between buffers: split
      const float* s = src.data();
      constexpr int64_t kChunk = 1 << 14;  // floats
      const profiler::Region region("tensor.copy");
#pragma omp parallel for schedule(static) firstprivate(region)
      for (int64_t i = 0; i < n; i += kChunk) std::memcpy(dst + i, s + i, size_t(std::min(kChunk, n - i)) * sizeof(float));
      return;
    }
    if (n) std::memmove(dst, src.data(), size_t(n) * sizeof(float));
    return;
  }
  if (impl_->storage != src.impl()->storage) {
    strided_copy(shape(), dst, strides(), src.data(), src.strides());
    return;
  }
  // The same storage: the views may overlap, so read everything first.
  const std::vector<float> v = src.to_vector();
  strided_copy(shape(), dst, strides(), v.data(), contiguous_strides(shape()));
}

void Tensor::fill_(float value) {
  float* p = data();
  profiler::add_float_traffic(double(numel()));
  if (is_contiguous()) {
    const int64_t n = numel();
    const profiler::Region region("tensor.fill");
#pragma omp parallel for simd schedule(static) if (parallel: n > (1 << 18)) firstprivate(region)
    for (int64_t i = 0; i < n; ++i) p[i] = value;
    return;
  }
  for_each_offset(shape(), strides(), [&](int64_t off) { p[off] = value; });
}

// ---------------------------------------------------------------- autograd

bool Tensor::requires_grad() const { return checked(impl_).requires_grad; }

Tensor& Tensor::set_requires_grad(bool on) {
  if (checked(impl_).grad_fn)
    throw std::logic_error("set_requires_grad: only leaf tensors can change requires_grad");
  impl_->requires_grad = on;
  return *this;
}

Tensor Tensor::grad() const { return checked(impl_).grad; }

void Tensor::set_grad(const Tensor& g) {
  if (g.defined()) check_same_shape("Tensor::set_grad", shape(), g.shape());
  checked(impl_);
  impl_->grad = g;
}

void Tensor::zero_grad() {
  checked(impl_);
  impl_->grad = Tensor();
}

void Tensor::backward() const {
  if (numel() != 1)
    throw std::invalid_argument("Tensor::backward: implicit seed needs a single-element output, got " +
                                shape().str());
  run_backward(*this, Tensor::full(shape(), 1.0f));
}

void Tensor::backward(const Tensor& grad_out) const { run_backward(*this, grad_out); }

const std::shared_ptr<Node>& Tensor::grad_fn() const { return checked(impl_).grad_fn; }

}  // namespace genudc
