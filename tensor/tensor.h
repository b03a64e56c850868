// genudc tensor: float32, rank <= 5, NCDHW, 64-byte-aligned storage from a caching allocator.
//
// The engine's promise: a readable CPU reference first; every fast kernel has a reference twin and a
// test against it; every primitive op has a numerical gradient check.
//
// A Tensor is a cheap handle (shared_ptr) to a TensorImpl: storage + offset + shape + strides (in
// elements), plus autograd state (requires_grad, grad, and the Node that produced it). Views
// (reshape of a contiguous tensor, permute, slice) share storage. Kernels require contiguous inputs:
// call contiguous() first (a no-op when already contiguous).
#pragma once
#include <array>
#include <atomic>
#include <cstddef>
#include <cstdint>
#include <initializer_list>
#include <memory>
#include <string>
#include <vector>

namespace genudc {

constexpr int kMaxRank = 5;

// Shape: up to 5 extents. Negative dims index from the back, as in PyTorch.
struct Shape {
  std::array<int64_t, kMaxRank> d{};
  int rank = 0;

  Shape() = default;
  Shape(std::initializer_list<int64_t> dims);
  explicit Shape(const std::vector<int64_t>& dims);
  int64_t operator[](int i) const { return d[i]; }
  int64_t& operator[](int i) { return d[i]; }
  int64_t numel() const;
  std::vector<int64_t> vec() const { return std::vector<int64_t>(d.begin(), d.begin() + rank); }
  bool operator==(const Shape& o) const;
  bool operator!=(const Shape& o) const { return !(*this == o); }
  std::string str() const;  // "(2, 6, 5, 5, 5)"
};

// Throws std::invalid_argument "<what>: shapes (a) and (b) ..." naming both shapes.
[[noreturn]] void throw_shape_error(const std::string& what, const Shape& a, const Shape& b);
// Throws if a != b, naming `what` and both shapes.
void check_same_shape(const std::string& what, const Shape& a, const Shape& b);

struct Storage;  // aligned float buffer, returned to the caching allocator on destruction
struct Node;     // autograd node (autograd.h)
class Rng;       // rng.h

struct TensorImpl;

// Handles and the tape. Every Tensor counts as a handle of its TensorImpl (TensorImpl::handles); the
// autograd tape's own references (Node::inputs, GradRef in autograd.h) do not. When the last handle of
// an op's output (a tensor with a grad_fn) goes, its values go with it (back to the allocator) while
// its autograd state stays for backward: an intermediate that no backward function saved (the inputs
// of add, reshape, concat, upsampling) is freed as soon as the forward code drops it, as in PyTorch.
// Values that a backward function needs are saved as handles (usually detach()ed views), so they stay.
class Tensor {
 public:
  Tensor() = default;
  explicit Tensor(std::shared_ptr<TensorImpl> impl);
  Tensor(const Tensor& o);
  Tensor(Tensor&& o) noexcept : impl_(std::move(o.impl_)) {}
  Tensor& operator=(const Tensor& o);
  Tensor& operator=(Tensor&& o) noexcept;
  ~Tensor() { drop(); }

  // --- creation (contiguous; values of empty() are unspecified) ---
  static Tensor empty(const Shape& shape);
  static Tensor zeros(const Shape& shape);
  static Tensor ones(const Shape& shape);
  static Tensor full(const Shape& shape, float value);
  static Tensor from_vector(const Shape& shape, const std::vector<float>& values);
  static Tensor scalar(float value);  // shape ()
  static Tensor uniform(const Shape& shape, float lo, float hi, Rng& rng);
  // mean + stddev * N(0, 1): one word of rng seeds a chunked, vectorised fill (tensor/kernels/normal.h),
  // the same bits for every thread count; not the values of per-element rng.normal() draws.
  static Tensor normal(const Shape& shape, float mean, float stddev, Rng& rng);

  // --- metadata ---
  bool defined() const { return impl_ != nullptr; }
  const Shape& shape() const;
  int dim() const { return shape().rank; }
  int64_t size(int d) const;  // d may be negative
  int64_t numel() const { return shape().numel(); }
  const std::array<int64_t, kMaxRank>& strides() const;
  bool is_contiguous() const;
  std::string str() const;  // "Tensor(2, 3) [0.1, ...]" for debugging

  // --- data access (pointer already includes the view's offset) ---
  float* data();
  const float* data() const;
  float item() const;                                  // numel() == 1
  float at(std::initializer_list<int64_t> idx) const;  // strided element read (tests, debugging)
  std::vector<float> to_vector() const;                // contiguous copy, in logical order

  // --- copies and views ---
  Tensor contiguous() const;   // autograd-aware; returns *this when already contiguous
  Tensor clone() const;        // contiguous copy without autograd history
  Tensor detach() const;       // shares storage, no history, requires_grad false
  void copy_(const Tensor& src);  // in-place copy of values (same shape), no autograd
  void fill_(float value);        // in-place, no autograd

  // --- autograd ---
  bool requires_grad() const;
  Tensor& set_requires_grad(bool on = true);  // leaf tensors only
  Tensor grad() const;          // undefined until a backward pass reached this tensor
  void set_grad(const Tensor& g);
  void zero_grad();             // drops the gradient
  void backward() const;                    // scalar output: seeds d(out)/d(out) = 1
  void backward(const Tensor& grad_out) const;
  const std::shared_ptr<Node>& grad_fn() const;

  TensorImpl* impl() const { return impl_.get(); }
  const std::shared_ptr<TensorImpl>& impl_ptr() const { return impl_; }

 private:
  void drop();  // releases this handle (and the values of an op output when it was the last)
  std::shared_ptr<TensorImpl> impl_;
};

struct TensorImpl {
  std::atomic<int64_t> handles{0};  // Tensor handles (not the tape's references), see class Tensor
  std::shared_ptr<Storage> storage;  // null once an op output's last handle went (values freed)
  int64_t offset = 0;  // in elements
  Shape shape;
  std::array<int64_t, kMaxRank> strides{};  // in elements
  bool requires_grad = false;
  Tensor grad;
  std::shared_ptr<Node> grad_fn;  // null for leaves and for tensors made without grad
};

inline Tensor::Tensor(std::shared_ptr<TensorImpl> impl) : impl_(std::move(impl)) {
  if (impl_) impl_->handles.fetch_add(1, std::memory_order_relaxed);
}
inline Tensor::Tensor(const Tensor& o) : impl_(o.impl_) {
  if (impl_) impl_->handles.fetch_add(1, std::memory_order_relaxed);
}
inline Tensor& Tensor::operator=(const Tensor& o) {
  if (o.impl_) o.impl_->handles.fetch_add(1, std::memory_order_relaxed);
  drop();
  impl_ = o.impl_;
  return *this;
}
inline Tensor& Tensor::operator=(Tensor&& o) noexcept {
  if (this != &o) {
    drop();
    impl_ = std::move(o.impl_);
  }
  return *this;
}
inline void Tensor::drop() {
  if (impl_ && impl_->handles.fetch_sub(1, std::memory_order_acq_rel) == 1 && impl_->grad_fn) impl_->storage.reset();
  impl_.reset();
}

// Contiguous strides of a shape (row-major, last dim fastest).
std::array<int64_t, kMaxRank> contiguous_strides(const Shape& shape);
// A view of `base`'s storage with the given geometry (no autograd history).
Tensor make_view(const Tensor& base, const Shape& shape, const std::array<int64_t, kMaxRank>& strides,
                 int64_t offset);

// --- storage: caching allocator statistics (bytes) ---
struct AllocatorStats {
  size_t live_bytes = 0;    // held by live storages
  size_t cached_bytes = 0;  // freed blocks kept for reuse
  size_t peak_live_bytes = 0;
};
AllocatorStats allocator_stats();
void allocator_release_cache();  // return cached blocks to the OS
void allocator_reset_peak();

}  // namespace genudc
