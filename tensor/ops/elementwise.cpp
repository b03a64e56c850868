// Element-wise ops: binary with numpy broadcasting, unary maps, scale, clamp. Forward and backward
// side by side. Loops are plain and auto-vectorise; big ones are split statically over threads.
#include <stdexcept>

#include "../autograd.h"
#include "../ops.h"
#include "../profiler.h"
#include "elementwise_ref.h"
#include "internal.h"

namespace genudc {

// ---------------------------------------------------------------- broadcasting geometry

BroadcastGeom broadcast_geometry(const char* op, const Shape& a, const Shape& b) {
  BroadcastGeom g;
  const int r = a.rank > b.rank ? a.rank : b.rank;
  g.out.rank = r;
  // extents and contiguous strides aligned at the right, 0 where an operand broadcasts
  std::array<int64_t, kMaxRank> ext{}, sa{}, sb{};
  int64_t acc_a = 1, acc_b = 1;
  for (int d = r - 1; d >= 0; --d) {
    const int da = d - (r - a.rank), db = d - (r - b.rank);
    const int64_t ea = da >= 0 ? a[da] : 1, eb = db >= 0 ? b[db] : 1;
    if (ea != eb && ea != 1 && eb != 1) throw_shape_error(op, a, b);
    ext[d] = ea == 1 ? eb : ea;
    sa[d] = ea == 1 ? 0 : acc_a;
    sb[d] = eb == 1 ? 0 : acc_b;
    acc_a *= ea;
    acc_b *= eb;
    g.out[d] = ext[d];
  }
  // coalesce: merge dim d into d+1 (inner) when both operands step through them as one run
  int n = 0;
  for (int d = 0; d < r; ++d) {
    if (ext[d] == 1) continue;  // size-1 dims carry no index
    if (n > 0 && g.sa[n - 1] == sa[d] * ext[d] && g.sb[n - 1] == sb[d] * ext[d]) {
      g.ext[n - 1] *= ext[d];
      g.sa[n - 1] = sa[d];
      g.sb[n - 1] = sb[d];
    } else {
      g.ext[n] = ext[d];
      g.sa[n] = sa[d];
      g.sb[n] = sb[d];
      ++n;
    }
  }
  if (n == 0) g.ext[n++] = 1;  // all extents 1 (or rank 0): one element
  g.rank = n;
  return g;
}

// py[0 .. n) = f(pa[i * ia], pb[i * ib]): one run of the innermost dim, vectorised where a stride is 0 or 1.
template <class F>
static void broadcast_run(const float* pa, int64_t ia, const float* pb, int64_t ib, float* py, int64_t n, F f) {
  if (ia == 1 && ib == 1) {
#pragma omp simd
    for (int64_t i = 0; i < n; ++i) py[i] = f(pa[i], pb[i]);
  } else if (ia == 1) {
    const float vb = pb[0];
#pragma omp simd
    for (int64_t i = 0; i < n; ++i) py[i] = f(pa[i], vb);
  } else if (ib == 1) {
    const float va = pa[0];
#pragma omp simd
    for (int64_t i = 0; i < n; ++i) py[i] = f(va, pb[i]);
  } else {
    for (int64_t i = 0; i < n; ++i) py[i] = f(pa[i * ia], pb[i * ib]);
  }
}

// y[...] = f(a[...], b[...]) over the coalesced geometry; the innermost dim is the vector loop.
template <class F>
static void broadcast_loop(const BroadcastGeom& g, const float* a, const float* b, float* y, F f) {
  const int r = g.rank;
  const int64_t inner = g.ext[r - 1], ia = g.sa[r - 1], ib = g.sb[r - 1];
  int64_t outer = 1;
  for (int d = 0; d < r - 1; ++d) outer *= g.ext[d];
  const profiler::Region region("elementwise");
  if (outer == 1 && inner > kParallelGrain) {  // one long run (same shapes coalesce to one dim): split it
    constexpr int64_t kChunk = 1 << 13;
#pragma omp parallel for schedule(static) firstprivate(region)
    for (int64_t i0 = 0; i0 < inner; i0 += kChunk)
      broadcast_run(a + i0 * ia, ia, b + i0 * ib, ib, y + i0, inner - i0 < kChunk ? inner - i0 : kChunk, f);
    return;
  }
#pragma omp parallel for schedule(static) if (outer * inner > kParallelGrain && outer > 1) firstprivate(region)
  for (int64_t o = 0; o < outer; ++o) {
    int64_t oa = 0, ob = 0, rest = o;
    for (int d = r - 2; d >= 0; --d) {
      const int64_t idx = rest % g.ext[d];
      rest /= g.ext[d];
      oa += idx * g.sa[d];
      ob += idx * g.sb[d];
    }
    broadcast_run(a + oa, ia, b + ob, ib, y + o * inner, inner, f);
  }
}

Tensor expand_to(const Tensor& g, const Shape& shape) {
  const Tensor gc = g.contiguous();
  BroadcastGeom geom = broadcast_geometry("expand_to", gc.shape(), shape);
  if (geom.out != shape) throw_shape_error("expand_to", g.shape(), shape);
  Tensor out = Tensor::empty(shape);
  // the b operand is the (dense) target itself: its values are ignored, its geometry keeps reads in bounds
  broadcast_loop(geom, gc.data(), out.data(), out.data(), [](float x, float) { return x; });
  profiler::add_float_traffic(double(gc.numel() + out.numel()));
  return out;
}

template <BinaryOp op>
static Tensor binary_forward(const char* name, const Tensor& a, const Tensor& b) {
  const Tensor ac = a.contiguous(), bc = b.contiguous();
  const BroadcastGeom g = broadcast_geometry(name, ac.shape(), bc.shape());
  Tensor y = Tensor::empty(g.out);
  broadcast_loop(g, ac.data(), bc.data(), y.data(), [](float x, float z) { return binary_value<op>(x, z); });
  profiler::add_float_traffic(double(ac.numel() + bc.numel() + y.numel()));
  return y;
}

Tensor add(const Tensor& a, const Tensor& b) {
  const profiler::OpScope prof("add");
  Tensor y = binary_forward<BinaryOp::add>("add", a, b);
  if (needs_grad({&a, &b}))
    record(y, "add", {a, b}, [a = GradRef(a), b = GradRef(b)](const Tensor& g) {
      // An input of g's shape gets g itself, not a second handle from reduce_to_shape: g's only other
      // handle is run_backward's, so accumulate_grad adopts its buffer for the first input without a
      // gradient and copies it for the second (the residual add: one copy of g instead of two).
      for (const GradRef* in : {&a, &b})
        if (in->requires_grad()) {
          if (in->shape() == g.shape())
            accumulate_grad(*in, g);
          else
            accumulate_grad(*in, reduce_to_shape(g, in->shape()));
        }
    });
  return y;
}

Tensor sub(const Tensor& a, const Tensor& b) {
  const profiler::OpScope prof("sub");
  Tensor y = binary_forward<BinaryOp::sub>("sub", a, b);
  if (needs_grad({&a, &b}))
    record(y, "sub", {a, b}, [a = GradRef(a), b = GradRef(b)](const Tensor& g) {
      if (a.requires_grad()) accumulate_grad(a, reduce_to_shape(g, a.shape()));
      if (b.requires_grad()) accumulate_grad(b, reduce_to_shape(neg(g), b.shape()));
    });
  return y;
}

Tensor mul(const Tensor& a, const Tensor& b) {
  const profiler::OpScope prof("mul");
  Tensor y = binary_forward<BinaryOp::mul>("mul", a, b);
  if (needs_grad({&a, &b}))
    record(y, "mul", {a, b}, [a, b](const Tensor& g) {
      if (a.requires_grad()) accumulate_grad(a, reduce_to_shape(mul(g, b), a.shape()));
      if (b.requires_grad()) accumulate_grad(b, reduce_to_shape(mul(g, a), b.shape()));
    });
  return y;
}

Tensor div(const Tensor& a, const Tensor& b) {
  const profiler::OpScope prof("div");
  Tensor y = binary_forward<BinaryOp::div>("div", a, b);
  if (needs_grad({&a, &b}))
    record(y, "div", {a, b}, [a, b](const Tensor& g) {
      const Tensor g_over_b = div(g, b);
      if (a.requires_grad()) accumulate_grad(a, reduce_to_shape(g_over_b, a.shape()));
      // d(a/b)/db = -(a/b)/b
      if (b.requires_grad()) accumulate_grad(b, reduce_to_shape(neg(mul(g_over_b, div(a, b))), b.shape()));
    });
  return y;
}

// ---------------------------------------------------------------- unary maps

// y[i] = f(x[i]) for contiguous buffers.
template <class F>
static void map_loop(int64_t n, const float* x, float* y, F f) {
  profiler::add_float_traffic(2.0 * double(n));
#pragma omp parallel for simd schedule(static) if (parallel: n > kParallelGrain)
  for (int64_t i = 0; i < n; ++i) y[i] = f(x[i]);
}

// g * f'(x) where f' needs the saved tensor `s` (x or y, per op): gx[i] = g[i] * d(s[i]).
template <class F>
static Tensor map2(const Tensor& g, const Tensor& s, F f) {
  const Tensor gc = g.contiguous();
  Tensor out = Tensor::empty(s.shape());
  const float* pg = gc.data();
  const float* ps = s.data();
  float* po = out.data();
  const int64_t n = out.numel();
  profiler::add_float_traffic(3.0 * double(n));
#pragma omp parallel for simd schedule(static) if (parallel: n > kParallelGrain)
  for (int64_t i = 0; i < n; ++i) po[i] = f(pg[i], ps[i]);
  return out;
}

template <UnaryOp op>
static Tensor unary_forward(const Tensor& a) {
  const Tensor ac = a.contiguous();
  Tensor y = Tensor::empty(ac.shape());
  map_loop(ac.numel(), ac.data(), y.data(), [](float x) { return unary_value<op>(x); });
  return y;
}

Tensor neg(const Tensor& a) {
  const profiler::OpScope prof("neg");
  Tensor y = unary_forward<UnaryOp::neg>(a);
  if (needs_grad({&a}))
    record(y, "neg", {a}, [a = GradRef(a)](const Tensor& g) { accumulate_grad(a, neg(g)); });
  return y;
}

// Ops whose derivative is a function of the output y (exp, sqrt, sigmoid, tanh): save y only.
// y is saved detached so the node does not keep its own output's graph alive.
template <UnaryOp op>
static Tensor unary_saving_output(const char* name, const Tensor& a) {
  const profiler::OpScope prof(name);
  Tensor y = unary_forward<op>(a);
  if (needs_grad({&a})) {
    const Tensor ys = y.detach();
    record(y, name, {a}, [a = GradRef(a), ys](const Tensor& g) {
      accumulate_grad(a, map2(g, ys, [](float gi, float yi) { return gi * unary_deriv<op>(0.0f, yi); }));
    });
  }
  return y;
}

// Ops whose derivative needs the input x (log, silu): save x (already alive as the input).
template <UnaryOp op>
static Tensor unary_saving_input(const char* name, const Tensor& a) {
  const profiler::OpScope prof(name);
  Tensor y = unary_forward<op>(a);
  if (needs_grad({&a})) {
    const Tensor xs = a.contiguous().detach();
    record(y, name, {a}, [a = GradRef(a), xs](const Tensor& g) {
      // log and silu derivatives use only x: y is not recomputed
      accumulate_grad(a, map2(g, xs, [](float gi, float xi) { return gi * unary_deriv<op>(xi, 0.0f); }));
    });
  }
  return y;
}

Tensor exp(const Tensor& a) { return unary_saving_output<UnaryOp::exp>("exp", a); }
Tensor sqrt(const Tensor& a) { return unary_saving_output<UnaryOp::sqrt>("sqrt", a); }
Tensor sigmoid(const Tensor& a) { return unary_saving_output<UnaryOp::sigmoid>("sigmoid", a); }
Tensor tanh(const Tensor& a) { return unary_saving_output<UnaryOp::tanh>("tanh", a); }
Tensor log(const Tensor& a) { return unary_saving_input<UnaryOp::log>("log", a); }
Tensor silu(const Tensor& a) { return unary_saving_input<UnaryOp::silu>("silu", a); }

Tensor scale(const Tensor& a, float s) {
  const profiler::OpScope prof("scale");
  const Tensor ac = a.contiguous();
  Tensor y = Tensor::empty(ac.shape());
  map_loop(ac.numel(), ac.data(), y.data(), [s](float x) { return x * s; });
  if (needs_grad({&a}))
    record(y, "scale", {a}, [a = GradRef(a), s](const Tensor& g) { accumulate_grad(a, scale(g, s)); });
  return y;
}

Tensor add_scalar(const Tensor& a, float s) {
  const profiler::OpScope prof("add_scalar");
  const Tensor ac = a.contiguous();
  Tensor y = Tensor::empty(ac.shape());
  map_loop(ac.numel(), ac.data(), y.data(), [s](float x) { return x + s; });
  if (needs_grad({&a}))
    record(y, "add_scalar", {a}, [a = GradRef(a)](const Tensor& g) { accumulate_grad(a, g); });
  return y;
}

Tensor clamp(const Tensor& a, float lo, float hi) {
  const profiler::OpScope prof("clamp");
  if (!(lo <= hi)) throw std::invalid_argument("clamp: lo " + std::to_string(lo) + " > hi " + std::to_string(hi));
  const Tensor ac = a.contiguous();
  Tensor y = Tensor::empty(ac.shape());
  map_loop(ac.numel(), ac.data(), y.data(), [lo, hi](float x) { return x < lo ? lo : (x > hi ? hi : x); });
  if (needs_grad({&a})) {
    const Tensor xs = ac.detach();
    record(y, "clamp", {a}, [a = GradRef(a), xs, lo, hi](const Tensor& g) {
      accumulate_grad(a, map2(g, xs, [lo, hi](float gi, float xi) { return xi >= lo && xi <= hi ? gi : 0.0f; }));
    });
  }
  return y;
}

}  // namespace genudc
