#include "autograd.h"

#include <algorithm>
#include <memory>
#include <stdexcept>
#include <unordered_map>
#include <unordered_set>

#include "profiler.h"
#include "storage.h"

namespace genudc {

static thread_local bool g_grad_enabled = true;

bool grad_enabled() { return g_grad_enabled; }
NoGradGuard::NoGradGuard() : prev_(g_grad_enabled) { g_grad_enabled = false; }
NoGradGuard::~NoGradGuard() { g_grad_enabled = prev_; }

bool needs_grad(std::initializer_list<const Tensor*> inputs) {
  if (!g_grad_enabled) return false;
  for (const Tensor* t : inputs)
    if (t && t->defined() && t->requires_grad()) return true;
  return false;
}

bool needs_grad(const std::vector<Tensor>& inputs) {
  if (!g_grad_enabled) return false;
  for (const Tensor& t : inputs)
    if (t.defined() && t.requires_grad()) return true;
  return false;
}

void record(Tensor& out, const char* name, const std::vector<Tensor>& inputs,
            std::function<void(const Tensor& grad_out)> backward) {
  auto node = std::make_shared<Node>();
  node->name = name;
  for (const Tensor& t : inputs)
    if (t.defined() && t.requires_grad()) node->inputs.push_back(t.impl_ptr());
  node->backward = std::move(backward);
  out.impl()->requires_grad = true;
  out.impl()->grad_fn = std::move(node);
}

void accumulate_grad(const Tensor& input, const Tensor& g) { accumulate_grad(GradRef(input), g); }

void accumulate_grad(const GradRef& input, const Tensor& g) {
  TensorImpl* impl = input.impl();
  check_same_shape(std::string("accumulate_grad into ") + (impl->grad_fn ? impl->grad_fn->name : "leaf"),
                   impl->shape, g.shape());
  if (!impl->grad.defined()) {
    // Adopt g when nobody else can see its buffer (a fresh temporary); otherwise copy it.
    const bool sole_owner = g.impl_ptr().use_count() == 1 && g.impl()->storage.use_count() == 1;
    const bool adopt = sole_owner && g.is_contiguous() && !g.grad_fn();
    impl->grad = adopt ? g : g.clone();
    if (!adopt) profiler::add_float_traffic(2.0 * double(g.numel()));
    return;
  }
  Tensor& acc = impl->grad;
  float* a = acc.data();
  const Tensor gc = g.is_contiguous() ? g : g.clone();
  const float* b = gc.data();
  const int64_t n = acc.numel();
  profiler::add_float_traffic(3.0 * double(n));
  const profiler::Region region("autograd.accumulate");
#pragma omp parallel for simd schedule(static) if (parallel: n > 65536) firstprivate(region)
  for (int64_t i = 0; i < n; ++i) a[i] += b[i];
}

Tensor grad_accumulator(const GradRef& input) {
  TensorImpl* impl = input.impl();
  if (!impl->grad.defined()) impl->grad = Tensor::zeros(impl->shape);
  return impl->grad;
}

namespace {
// The leaf inputs of a node (tensors without a grad_fn), each once (an op may take the same leaf twice).
std::vector<Tensor> leaf_inputs(const Node& node) {
  std::vector<Tensor> out;
  for (const auto& t : node.inputs)
    if (!t->grad_fn && std::none_of(out.begin(), out.end(), [&](const Tensor& o) { return o.impl() == t.get(); }))
      out.push_back(Tensor(t));
  return out;
}

// Per leaf, the nodes of the graph that have not run yet and take it as an input.
class LeafCounter {
 public:
  explicit LeafCounter(const std::vector<std::shared_ptr<TensorImpl>>& order) {
    for (const auto& t : order)
      for (const Tensor& leaf : leaf_inputs(*t->grad_fn)) ++pending_[leaf.impl()];
  }
  // After a node with these leaf inputs ran: the leaves whose last consumer it was (and that got a gradient).
  std::vector<Tensor> ran(const std::vector<Tensor>& leaves) {
    std::vector<Tensor> final_leaves;
    for (const Tensor& t : leaves)
      if (--pending_[t.impl()] == 0 && t.grad().defined()) final_leaves.push_back(t);
    return final_leaves;
  }

 private:
  std::unordered_map<TensorImpl*, int> pending_;
};
}  // namespace

void run_backward(const Tensor& root, const Tensor& grad_root, const LeafFinalHook& on_final) {
  check_same_shape("backward seed", root.shape(), grad_root.shape());
  if (!root.requires_grad())
    throw std::logic_error("backward: the output does not require grad (no input needs a gradient)");
  NoGradGuard no_grad;
  const profiler::GroupScope group("backward", profiler::Phase::backward);  // its own time: the tape walk

  // Topological order by iterative DFS over tensors that have a grad_fn.
  // Strong references: running a node frees its inputs' last other owners.
  std::vector<std::shared_ptr<TensorImpl>> order;
  std::unordered_set<TensorImpl*> seen;
  std::vector<std::pair<std::shared_ptr<TensorImpl>, size_t>> stack;
  if (root.grad_fn()) {
    stack.push_back({root.impl_ptr(), 0});
    seen.insert(root.impl());
  }
  while (!stack.empty()) {
    const std::vector<std::shared_ptr<TensorImpl>>& inputs = stack.back().first->grad_fn->inputs;
    size_t& next = stack.back().second;
    if (next < inputs.size()) {
      const std::shared_ptr<TensorImpl>& child = inputs[next++];
      if (child->grad_fn && seen.insert(child.get()).second) stack.push_back({child, 0});
    } else {
      order.push_back(stack.back().first);
      stack.pop_back();
    }
  }

  accumulate_grad(root, grad_root);
  if (on_final && !root.grad_fn()) on_final({root});  // the root is a leaf: nothing else runs
  std::unique_ptr<LeafCounter> counter = on_final ? std::make_unique<LeafCounter>(order) : nullptr;
  for (auto it = order.rbegin(); it != order.rend(); ++it) {
    TensorImpl* t = it->get();
    std::shared_ptr<Node> node = t->grad_fn;
    const std::vector<Tensor> leaves = counter ? leaf_inputs(*node) : std::vector<Tensor>();
    Tensor g = t->grad;
    t->grad = Tensor();  // intermediate gradients are not kept
    if (g.defined()) {  // else no gradient reached this tensor
      if (!node->backward)
        throw std::logic_error(std::string("backward: the graph through '") + node->name +
                               "' was already freed by an earlier backward()");
      const profiler::OpScope op(node->name);
      node->backward(g);
    }
    // Free what backward saved and cut the graph: a second backward through it is an error.
    node->backward = nullptr;
    node->inputs.clear();
    if (counter) on_final(counter->ran(leaves));
  }
}

}  // namespace genudc
