#include "nn/module.h"

#include <stdexcept>

#include "tensor/autograd.h"

namespace genudc::nn {

static void check_name(const std::string& name) {
  if (name.empty() || name.find('.') != std::string::npos)
    throw std::invalid_argument("Module: bad name '" + name + "' (non-empty, no dots)");
}

Tensor Module::register_parameter(const std::string& name, Tensor t) {
  check_name(name);
  Tensor leaf = t.detach();
  leaf.set_requires_grad(true);
  params_.emplace_back(name, leaf);
  return leaf;
}

void Module::add_child(const std::string& name, std::unique_ptr<Module> child) {
  check_name(name);
  child->train(training_);
  children_.emplace_back(name, std::move(child));
}

void Module::collect(const std::string& prefix, NamedTensors& out) const {
  for (const auto& [name, t] : params_) out.emplace_back(prefix + name, t);
  for (const auto& [name, child] : children_) child->collect(prefix + name + ".", out);
}

NamedTensors Module::named_parameters() const {
  NamedTensors out;
  collect("", out);
  return out;
}

std::vector<Tensor> Module::parameters() const {
  std::vector<Tensor> out;
  for (auto& [name, t] : named_parameters()) out.push_back(t);
  return out;
}

int64_t Module::parameter_count() const {
  int64_t n = 0;
  for (auto& [name, t] : named_parameters()) n += t.numel();
  return n;
}

void Module::train(bool on) {
  training_ = on;
  for (auto& [name, child] : children_) child->train(on);
}

void Module::zero_grad() {
  for (auto& [name, t] : named_parameters()) t.zero_grad();
}

int norm_groups(int channels, int max_groups) {
  if (channels <= 0 || max_groups <= 0)
    throw std::invalid_argument("norm_groups: channels and max_groups must be positive");
  for (int g = std::min(channels, max_groups); g > 1; --g)
    if (channels % g == 0) return g;
  return 1;
}

}  // namespace genudc::nn
