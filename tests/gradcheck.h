// THE gradient checker of genudc. One OpCase describes an op twice:
//   - a double-precision reference: forward `ref_fwd` and backward `ref_bwd` (built on the templated
//     reference kernels), and
//   - the float Tensor op under test, `op`, which records itself on the tape.
// gradcheck() then checks, on random inputs drawn from each input's range:
//   1. gradient: central differences in double of loss = <ref_fwd(x), R> (R random, a projection of
//      the output, not a plain sum; the difference is taken per output before projecting, so the
//      outputs an element does not touch cancel exactly) against ref_bwd(x, R); relative step with
//      an absolute floor;
//      an element passes when rel err < tol or abs err < atol; at most `max_checked` elements (a
//      random subset) are perturbed;
//   2. wiring, forward: op(x) in float against ref_fwd(x) in double, within float tolerance;
//   3. wiring, backward: the tape's gradients for R against ref_bwd(x, R);
//   4. accumulation: with random gradients P pre-filled on the inputs, a second backward leaves
//      P + (the gradient of step 3).
// The report names the failing check, the worst element with its multi-index, and the errors.
#pragma once
#include <algorithm>
#include <cmath>
#include <functional>
#include <memory>
#include <numeric>
#include <sstream>
#include <string>
#include <vector>

#include "compare.h"
#include "tensor/autograd.h"
#include "tensor/cpu.h"
#include "tensor/ops.h"
#include "tensor/rng.h"
#include "tensor/tensor.h"

namespace genudc::gc {

using DVec = std::vector<double>;

struct Input {
  Shape shape;
  double lo = -1.0, hi = 1.0;  // values drawn uniformly from [lo, hi)
  bool grad = true;            // checked (requires grad) or a constant
};

struct OpCase {
  std::string name;
  std::vector<Input> inputs;
  Shape out_shape;
  // forward in double: inputs -> output values (out_shape.numel() of them)
  std::function<DVec(const std::vector<DVec>& in)> ref_fwd;
  // backward in double: ACCUMULATES d<out, gout>/d in[i] into gin[i] (sized, zero-filled; empty when
  // input i has grad = false)
  std::function<void(const std::vector<DVec>& in, const DVec& gout, std::vector<DVec>& gin)> ref_bwd;
  // the float op under test
  std::function<Tensor(const std::vector<Tensor>& in)> op;
};

struct Options {
  uint64_t seed = 1234;
  double rel_step = 1e-5;      // h = rel_step * max(|x|, step_floor)
  double step_floor = 1.0;
  double tol = 1e-6;           // gradient: relative error
  double atol = 1e-8;          // gradient: absolute error (rounding of a scalar loss over ~1k terms)
  double fwd_tol = 2e-5;       // wiring: |float - double| <= fwd_tol * max(1, max |double|)
  double bwd_tol = 5e-5;       // wiring: same for gradients
  size_t max_checked = 2000;   // perturbed elements, over all inputs
};

struct Report {
  bool ok = true;
  std::string message;  // one line per check
  double worst_grad_rel = 0, worst_fwd = 0, worst_bwd = 0;
  size_t checked = 0;
};

inline std::string index_str(const Shape& s, int64_t flat) {
  std::vector<int64_t> idx(size_t(s.rank));
  for (int d = s.rank - 1; d >= 0; --d) {
    idx[size_t(d)] = flat % s[d];
    flat /= s[d];
  }
  std::ostringstream os;
  os << "[";
  for (size_t i = 0; i < idx.size(); ++i) os << (i ? ", " : "") << idx[i];
  os << "]";
  return os.str();
}

inline DVec to_dvec(const Tensor& t) {
  const std::vector<float> v = t.to_vector();
  return DVec(v.begin(), v.end());
}

inline Tensor to_tensor(const Shape& s, const DVec& v) {
  return Tensor::from_vector(s, std::vector<float>(v.begin(), v.end()));
}

// Compares `got` (float) with `want` (double) relative to max(1, max |want|) (compare.h); returns
// the worst scaled error and writes its index.
inline double wiring_error(const DVec& got, const DVec& want, int64_t& worst) {
  const testing::Worst w = testing::worst_error(got, want, testing::Tolerance{0, 0, 1, 1});
  worst = int64_t(w.index);
  return w.ratio;
}

// The double references run thousands of times on tiny shapes: one thread avoids paying an OpenMP
// fork per call. Restores the thread count on scope exit.
class SingleThreadScope {
 public:
  SingleThreadScope() : prev_(num_threads()) { set_num_threads(1); }
  ~SingleThreadScope() { set_num_threads(prev_); }

 private:
  int prev_;
};

inline Report gradcheck(const OpCase& c, const Options& o = Options()) {
  Report rep;
  std::ostringstream msg;
  Rng rng(o.seed);
  const size_t n_in = c.inputs.size();
  // float-representable inputs, so the float op and the double reference see the same values
  std::vector<DVec> x(n_in);
  for (size_t i = 0; i < n_in; ++i) {
    x[i].resize(size_t(c.inputs[i].shape.numel()));
    for (double& v : x[i]) v = double(float(c.inputs[i].lo + (c.inputs[i].hi - c.inputs[i].lo) * rng.uniform_double()));
  }
  const int64_t n_out = c.out_shape.numel();
  DVec R(static_cast<size_t>(n_out));
  for (double& r : R) r = double(rng.normal());

  // ---- 1. gradient of the double reference against central differences
  std::vector<DVec> ana(n_in);
  auto single_thread = std::make_unique<SingleThreadScope>();
  for (size_t i = 0; i < n_in; ++i)
    if (c.inputs[i].grad) ana[i].assign(x[i].size(), 0.0);
  {
    const DVec y = c.ref_fwd(x);
    if (int64_t(y.size()) != n_out) {
      rep.ok = false;
      rep.message = c.name + ": ref_fwd gives " + std::to_string(y.size()) + " values for out_shape " + c.out_shape.str();
      return rep;
    }
  }
  c.ref_bwd(x, R, ana);
  std::vector<std::pair<size_t, int64_t>> elems;  // (input, flat index)
  for (size_t i = 0; i < n_in; ++i)
    if (c.inputs[i].grad)
      for (int64_t k = 0; k < int64_t(x[i].size()); ++k) elems.push_back({i, k});
  if (elems.size() > o.max_checked) {  // a seeded random subset
    for (size_t k = 0; k < o.max_checked; ++k) std::swap(elems[k], elems[k + rng.below(elems.size() - k)]);
    elems.resize(o.max_checked);
  }
  rep.checked = elems.size();
  double worst_rel = -1, worst_num = 0, worst_ana = 0;
  bool worst_pass = true;  // the worst element is a failing one as soon as one fails
  std::pair<size_t, int64_t> worst_at{0, 0};
  for (const auto& [i, k] : elems) {
    double& xv = x[i][size_t(k)];
    const double h = o.rel_step * std::max(std::abs(xv), o.step_floor);
    const double num = genudc::testing::central_difference(xv, h, R, [&] { return c.ref_fwd(x); });
    const double an = ana[i][size_t(k)];
    const double err = std::abs(num - an);
    const double rel = err / std::max({std::abs(num), std::abs(an), 1e-300});
    const bool pass = rel < o.tol || err < o.atol;
    if ((!pass && worst_pass) || (pass == worst_pass && rel > worst_rel)) {
      worst_rel = rel, worst_num = num, worst_ana = an, worst_at = {i, k}, worst_pass = pass;
    }
  }
  const bool grad_ok = worst_pass;
  rep.worst_grad_rel = worst_rel;
  msg << c.name << ": gradient " << (grad_ok ? "ok" : "FAILED") << " (" << elems.size()
      << " elements), worst rel err " << worst_rel << " at input " << worst_at.first
      << index_str(c.inputs[worst_at.first].shape, worst_at.second) << ": numeric " << worst_num << " analytic "
      << worst_ana << "\n";
  rep.ok = grad_ok;

  single_thread.reset();  // the float op runs with the caller's threads

  // ---- 2. the float op's forward against the double reference
  std::vector<Tensor> leaves(n_in);
  auto make_leaves = [&]() {
    for (size_t i = 0; i < n_in; ++i) {
      leaves[i] = to_tensor(c.inputs[i].shape, x[i]);
      if (c.inputs[i].grad) leaves[i].set_requires_grad();
    }
  };
  make_leaves();
  const Tensor Rf = to_tensor(c.out_shape, R);
  Tensor y = c.op(leaves);
  if (y.shape() != c.out_shape) {
    rep.ok = false;
    rep.message = msg.str() + c.name + ": op output shape " + y.shape().str() + " != " + c.out_shape.str();
    return rep;
  }
  int64_t at = 0;
  rep.worst_fwd = wiring_error(to_dvec(y), c.ref_fwd(x), at);
  const bool fwd_ok = rep.worst_fwd <= o.fwd_tol;
  msg << c.name << ": float forward " << (fwd_ok ? "ok" : "FAILED") << ", worst scaled err " << rep.worst_fwd
      << " at " << index_str(c.out_shape, at) << "\n";
  rep.ok = rep.ok && fwd_ok;

  // ---- 3. the tape's backward against the double reference
  y.backward(Rf);
  std::vector<Tensor> g1(n_in);
  bool bwd_ok = true;
  for (size_t i = 0; i < n_in; ++i) {
    if (!c.inputs[i].grad) continue;
    g1[i] = leaves[i].grad();
    if (!g1[i].defined()) {
      bwd_ok = false;
      msg << c.name << ": input " << i << " got no gradient\n";
      continue;
    }
    const double e = wiring_error(to_dvec(g1[i]), ana[i], at);
    if (e > rep.worst_bwd) rep.worst_bwd = e;
    if (e > o.bwd_tol) {
      bwd_ok = false;
      msg << c.name << ": float backward FAILED for input " << i << ", scaled err " << e << " at "
          << index_str(c.inputs[i].shape, at) << ": tape " << g1[i].to_vector()[size_t(at)] << " reference "
          << ana[i][size_t(at)] << "\n";
    }
  }
  if (bwd_ok) msg << c.name << ": float backward ok, worst scaled err " << rep.worst_bwd << "\n";
  rep.ok = rep.ok && bwd_ok;

  // ---- 4. backward accumulates into pre-filled gradients
  make_leaves();
  std::vector<DVec> pre(n_in);
  for (size_t i = 0; i < n_in; ++i) {
    if (!c.inputs[i].grad) continue;
    pre[i].resize(x[i].size());
    for (double& p : pre[i]) p = double(rng.normal());
    leaves[i].set_grad(to_tensor(c.inputs[i].shape, pre[i]));
  }
  c.op(leaves).backward(Rf);
  bool acc_ok = true;
  for (size_t i = 0; i < n_in && bwd_ok; ++i) {
    if (!c.inputs[i].grad) continue;
    const std::vector<float> got = leaves[i].grad().to_vector(), first = g1[i].to_vector();
    for (size_t k = 0; k < got.size(); ++k) {
      const float want = float(pre[i][k]) + first[k];
      if (!(std::abs(got[k] - want) <= 1e-5f * (1.0f + std::abs(want)))) {
        acc_ok = false;
        msg << c.name << ": accumulation FAILED for input " << i << " at " << index_str(c.inputs[i].shape, int64_t(k))
            << ": " << got[k] << " != pre-filled " << pre[i][k] << " + " << first[k] << "\n";
        break;
      }
    }
  }
  if (acc_ok) msg << c.name << ": accumulates into pre-filled gradients\n";
  rep.ok = rep.ok && acc_ok;
  rep.message = msg.str();
  return rep;
}

// Helper: an OpCase input list where every input has the same range.
inline std::vector<Input> inputs_of(const std::vector<Shape>& shapes, double lo = -1, double hi = 1) {
  std::vector<Input> v;
  for (const Shape& s : shapes) v.push_back({s, lo, hi, true});
  return v;
}

}  // namespace genudc::gc

// REQUIREs the report, printing it on failure (and with -s).
#define REQUIRE_GRADCHECK(opcase, ...)                                     \
  do {                                                                     \
    const ::genudc::gc::Report rep_ = ::genudc::gc::gradcheck(opcase, ##__VA_ARGS__); \
    INFO(rep_.message);                                                    \
    REQUIRE(rep_.ok);                                                      \
  } while (0)
