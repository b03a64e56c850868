// genudc autograd: a dynamic tape.
//
// An op whose inputs need gradients records a Node on its output: the inputs (edges of the graph), the
// name, and a backward function that captures only what it needs (saved tensors, shapes, scalars).
// Tensor::backward() orders the graph topologically (DFS) and calls the nodes in reverse. Each backward
// function receives d(loss)/d(output) and must ACCUMULATE into its inputs with accumulate_grad(); it
// runs with gradient recording off. After a node ran, its backward function is destroyed, which frees
// the buffers it saved, and the intermediate output's gradient is dropped: after a step only leaves
// (parameters) hold gradients.
//
// How an op records itself (see tensor/ops/*.cpp):
//
//   Tensor out = Tensor::empty(shape);
//   ... forward kernel ...
//   if (needs_grad({a, b}))
//     record(out, "mul", {a, b}, [a, b](const Tensor& g) {
//       if (a.requires_grad()) accumulate_grad(a, g * b);   // shapes reduced to a's shape
//       if (b.requires_grad()) accumulate_grad(b, g * a);
//     });
//
// A backward function captures an input as a Tensor (a handle: its values stay alive) only when it
// reads the values; an input it only sends a gradient to is captured as a GradRef (below), and values
// it reads through a copy are saved as that copy (x.contiguous().detach()), so that every op output
// nobody saved is freed as soon as the forward code drops it (class Tensor, tensor.h).
#pragma once
#include <functional>
#include <initializer_list>
#include <vector>

#include "tensor.h"

namespace genudc {

struct Node {
  const char* name = "";
  // Only inputs that require grad are kept; the edges of the graph, not handles: they do not keep an
  // input's values alive (class Tensor, tensor.h).
  std::vector<std::shared_ptr<TensorImpl>> inputs;
  std::function<void(const Tensor& grad_out)> backward;
};

// Gradient recording is on by default; NoGradGuard turns it off for its scope (per thread).
bool grad_enabled();
class NoGradGuard {
 public:
  NoGradGuard();
  ~NoGradGuard();
  NoGradGuard(const NoGradGuard&) = delete;
  NoGradGuard& operator=(const NoGradGuard&) = delete;

 private:
  bool prev_;
};

// True when recording is on and any input requires grad.
bool needs_grad(std::initializer_list<const Tensor*> inputs);
bool needs_grad(const std::vector<Tensor>& inputs);
inline bool needs_grad(std::initializer_list<Tensor> inputs) { return needs_grad(std::vector<Tensor>(inputs)); }

// Makes `out` a non-leaf requiring grad whose gradient flows to `inputs` through `backward`.
void record(Tensor& out, const char* name, const std::vector<Tensor>& inputs,
            std::function<void(const Tensor& grad_out)> backward);

// An op input as a backward function that needs only its gradient slot sees it (add, reshape, concat,
// upsampling: their backward moves g, never reads the input's values). Unlike a captured Tensor it is
// not a handle, so the input's values are freed as soon as the forward code drops it.
class GradRef {
 public:
  GradRef() = default;
  explicit GradRef(const Tensor& t) : impl_(t.impl_ptr()) {}
  bool defined() const { return impl_ != nullptr; }
  bool requires_grad() const { return impl_ && impl_->requires_grad; }
  const Shape& shape() const { return impl_->shape; }
  TensorImpl* impl() const { return impl_.get(); }

 private:
  std::shared_ptr<TensorImpl> impl_;
};

// input.grad += g (g must have input's shape; it is copied or added, never aliased).
void accumulate_grad(const Tensor& input, const Tensor& g);
void accumulate_grad(const GradRef& input, const Tensor& g);

// For a backward kernel that ADDS (+=) its gradient for `input` into a buffer: input's gradient itself
// when it has one (contiguous: accumulate_grad keeps it so), else a zeroed tensor installed as it. Saves
// a zeroed buffer and accumulate_grad's pass over both. Not always the same bits as accumulate_grad: a
// kernel whose last step is an FMA rounds a + b * c once instead of twice.
Tensor grad_accumulator(const GradRef& input);

// Called by run_backward after each node ran, in the calling thread, with the leaves (tensors without a
// grad_fn, e.g. parameters) whose gradient became final at that node: every node of the graph that has
// the leaf as an input has run, so nothing adds to leaf.grad() for the rest of this backward. Often
// empty (it is also a point to poll other work, e.g. non-blocking communication). Leaves no gradient
// path reaches are never reported.
using LeafFinalHook = std::function<void(const std::vector<Tensor>& final_leaves)>;

// Runs reverse-mode differentiation from `root` seeded with `grad_root` (same shape as root).
void run_backward(const Tensor& root, const Tensor& grad_root, const LeafFinalHook& on_final = {});

}  // namespace genudc
