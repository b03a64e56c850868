// genudc nn: a module API shaped like the PyTorch C++ frontend (register_parameter / register_module,
// named_parameters(), train()/eval(), options structs with chained setters and PyTorch's defaults)
// without its machinery: no ModuleHolder / TORCH_MODULE / AnyModule, plain classes instead.
//
// A Module owns its parameters (leaf Tensors with requires_grad) and its children (std::unique_ptr, registered by name). named_parameters()
// walks them in registration order with dotted names ("down.0.res.1.conv1.weight"): the names are the
// checkpoint keys and the keys of the PyTorch golden fixtures. Modules are neither copyable nor
// movable (parents keep plain pointers to their children); build them in place or hold them by
// std::unique_ptr.
//
// Options structs take the required fields in the constructor and have chained setters with PyTorch's
// defaults: Conv3dOptions(3, 16, 3).stride(2).padding(1).
#pragma once
#include <cstdint>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "tensor/tensor.h"

// GENUDC_ARG(T, name) = default;  ->  chained setter name(v) returning *this, getter name().
#define GENUDC_ARG(T, name)                    \
 public:                                       \
  auto& name(const T& new_##name) {            \
    this->name##_ = new_##name;                \
    return *this;                              \
  }                                            \
  const T& name() const { return name##_; }    \
                                               \
 private:                                      \
  T name##_

namespace genudc::nn {

using NamedTensors = std::vector<std::pair<std::string, Tensor>>;

class Module {
 public:
  Module() = default;
  virtual ~Module() = default;
  Module(const Module&) = delete;
  Module& operator=(const Module&) = delete;

  // Parameters of this module and (recursively) its children, in registration order, dotted names.
  NamedTensors named_parameters() const;
  std::vector<Tensor> parameters() const;
  int64_t parameter_count() const;  // total number of scalars

  void train(bool on = true);  // recursive
  void eval() { train(false); }
  bool is_training() const { return training_; }
  void zero_grad();  // drops every parameter's gradient

  // Registers `t` as parameter `name` (a leaf: history dropped, requires_grad set) and returns it.
  Tensor register_parameter(const std::string& name, Tensor t);
  // Takes ownership of a child; returns a reference that lives as long as this module.
  template <class M>
  M& register_module(const std::string& name, std::unique_ptr<M> child) {
    M& ref = *child;
    add_child(name, std::move(child));
    return ref;
  }
  // A plain container child (e.g. "mid"), to group modules under one name.
  Module& register_group(const std::string& name) { return register_module(name, std::make_unique<Module>()); }

 private:
  void add_child(const std::string& name, std::unique_ptr<Module> child);
  void collect(const std::string& prefix, NamedTensors& out) const;

  NamedTensors params_;
  std::vector<std::pair<std::string, std::unique_ptr<Module>>> children_;
  bool training_ = true;
};

// An indexed list of modules ("0", "1", ...), like torch.nn.ModuleList.
template <class M>
class ModuleList : public Module {
 public:
  M& push_back(std::unique_ptr<M> m) {
    items_.push_back(m.get());
    return register_module(std::to_string(items_.size() - 1), std::move(m));
  }
  size_t size() const { return items_.size(); }
  M& operator[](size_t i) const { return *items_[i]; }

 private:
  std::vector<M*> items_;
};

// The number of GroupNorm groups for `channels`: the largest divisor of channels that is <= max_groups
// (= min(32, C) for the usual power-of-two widths).
int norm_groups(int channels, int max_groups = 32);

}  // namespace genudc::nn
