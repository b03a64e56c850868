// Scalar reference kernels of the element-wise family, templated on T (float for the op, double for
// gradient checks). Each unary op is a value and a derivative; the derivative gets x and y = f(x) so
// backward can use whichever the op saved.
#pragma once
#include <array>
#include <cmath>
#include <cstdint>

#include "../tensor.h"
#include "fast_math.h"

namespace genudc {

enum class UnaryOp { neg, exp, log, sqrt, sigmoid, tanh, silu };

// exp, sigmoid and silu use exp_t: the vectorisable exp_fast in float, std::exp in double.
template <UnaryOp op, class T>
inline T unary_value(T x) {
  if constexpr (op == UnaryOp::neg) return -x;
  if constexpr (op == UnaryOp::exp) return exp_t(x);
  if constexpr (op == UnaryOp::log) return std::log(x);
  if constexpr (op == UnaryOp::sqrt) return std::sqrt(x);
  if constexpr (op == UnaryOp::sigmoid) return T(1) / (T(1) + exp_t(-x));
  if constexpr (op == UnaryOp::tanh) return std::tanh(x);
  if constexpr (op == UnaryOp::silu) return x / (T(1) + exp_t(-x));
}

// d f / d x at x, with y = f(x). exp, sqrt, sigmoid and tanh use only y; log and silu only x.
template <UnaryOp op, class T>
inline T unary_deriv(T x, T y) {
  if constexpr (op == UnaryOp::neg) return T(-1);
  if constexpr (op == UnaryOp::exp) return y;
  if constexpr (op == UnaryOp::log) return T(1) / x;
  if constexpr (op == UnaryOp::sqrt) return T(0.5) / y;
  if constexpr (op == UnaryOp::sigmoid) return y * (T(1) - y);
  if constexpr (op == UnaryOp::tanh) return T(1) - y * y;
  if constexpr (op == UnaryOp::silu) {
    const T s = T(1) / (T(1) + exp_t(-x));
    return s * (T(1) + x * (T(1) - s));
  }
}

template <UnaryOp op, class T>
void unary_fwd_ref(int64_t n, const T* x, T* y) {
  for (int64_t i = 0; i < n; ++i) y[i] = unary_value<op>(x[i]);
}
// gx += gy * f'(x)
template <UnaryOp op, class T>
void unary_bwd_ref(int64_t n, const T* x, const T* gy, T* gx) {
  for (int64_t i = 0; i < n; ++i) gx[i] += gy[i] * unary_deriv<op>(x[i], unary_value<op>(x[i]));
}

enum class BinaryOp { add, sub, mul, div };

template <BinaryOp op, class T>
inline T binary_value(T a, T b) {
  if constexpr (op == BinaryOp::add) return a + b;
  if constexpr (op == BinaryOp::sub) return a - b;
  if constexpr (op == BinaryOp::mul) return a * b;
  if constexpr (op == BinaryOp::div) return a / b;
}

// Offsets of a and b (contiguous, numpy broadcasting) for the out element with flat index i.
// Written directly from the definition: one multi-index per element, no coalescing.
inline void broadcast_offsets_ref(const Shape& out, const Shape& a, const Shape& b, int64_t i, int64_t& ia,
                                  int64_t& ib) {
  ia = ib = 0;
  int64_t rest = i, sa = 1, sb = 1;
  for (int d = out.rank - 1; d >= 0; --d) {
    const int64_t idx = rest % out[d];
    rest /= out[d];
    const int da = d - (out.rank - a.rank), db = d - (out.rank - b.rank);
    if (da >= 0) {
      if (a[da] != 1) ia += idx * sa;
      sa *= a[da];
    }
    if (db >= 0) {
      if (b[db] != 1) ib += idx * sb;
      sb *= b[db];
    }
  }
}

template <BinaryOp op, class T>
void binary_fwd_ref(const Shape& out, const Shape& sa, const T* a, const Shape& sb, const T* b, T* y) {
  for (int64_t i = 0; i < out.numel(); ++i) {
    int64_t ia, ib;
    broadcast_offsets_ref(out, sa, sb, i, ia, ib);
    y[i] = binary_value<op>(a[ia], b[ib]);
  }
}

// ga += d/da, gb += d/db summed over broadcast positions (either may be null).
template <BinaryOp op, class T>
void binary_bwd_ref(const Shape& out, const Shape& sa, const T* a, const Shape& sb, const T* b, const T* gy, T* ga,
                    T* gb) {
  for (int64_t i = 0; i < out.numel(); ++i) {
    int64_t ia, ib;
    broadcast_offsets_ref(out, sa, sb, i, ia, ib);
    T da = 1, db = 1;
    if constexpr (op == BinaryOp::sub) db = -1;
    if constexpr (op == BinaryOp::mul) da = b[ib], db = a[ia];
    if constexpr (op == BinaryOp::div) da = T(1) / b[ib], db = -a[ia] / (b[ib] * b[ib]);
    if (ga) ga[ia] += gy[i] * da;
    if (gb) gb[ib] += gy[i] * db;
  }
}

// clamp: y = min(max(x, lo), hi); the gradient passes where lo <= x <= hi (as PyTorch), else 0.
template <class T>
void clamp_fwd_ref(int64_t n, const T* x, T lo, T hi, T* y) {
  for (int64_t i = 0; i < n; ++i) y[i] = x[i] < lo ? lo : (x[i] > hi ? hi : x[i]);
}
template <class T>
void clamp_bwd_ref(int64_t n, const T* x, T lo, T hi, const T* gy, T* gx) {
  for (int64_t i = 0; i < n; ++i)
    if (x[i] >= lo && x[i] <= hi) gx[i] += gy[i];
}

}  // namespace genudc
