// Reference kernels of the losses (per-element terms; the reduction is a sum, scaled for mean),
// templated on T.
#pragma once
#include <cmath>
#include <cstdint>

#include "fast_math.h"

namespace genudc {

enum class LossKind { mse, l1, kl_normal };

// Per-element loss term of (a, b): mse (a - b)^2, l1 |a - b|, kl_normal with a = mu, b = logvar.
template <LossKind k, class T>
inline T loss_term(T a, T b) {
  if constexpr (k == LossKind::mse) return (a - b) * (a - b);
  if constexpr (k == LossKind::l1) return std::abs(a - b);
  if constexpr (k == LossKind::kl_normal) return T(0.5) * (a * a + exp_t(b) - T(1) - b);
}
// d term / d a and d term / d b
template <LossKind k, class T>
inline void loss_term_grad(T a, T b, T& da, T& db) {
  if constexpr (k == LossKind::mse) da = T(2) * (a - b), db = -da;
  if constexpr (k == LossKind::l1) da = T((a > b) - (a < b)), db = -da;
  if constexpr (k == LossKind::kl_normal) da = a, db = T(0.5) * (exp_t(b) - T(1));
}

// out = mult * sum_i term(a_i, b_i)
template <LossKind k, class T>
T loss_fwd_ref(int64_t n, const T* a, const T* b, T mult) {
  T s = 0;
  for (int64_t i = 0; i < n; ++i) s += loss_term<k>(a[i], b[i]);
  return s * mult;
}
// ga += g * mult * d/da, gb += g * mult * d/db (either may be null)
template <LossKind k, class T>
void loss_bwd_ref(int64_t n, const T* a, const T* b, T g_mult, T* ga, T* gb) {
  for (int64_t i = 0; i < n; ++i) {
    T da, db;
    loss_term_grad<k>(a[i], b[i], da, db);
    if (ga) ga[i] += g_mult * da;
    if (gb) gb[i] += g_mult * db;
  }
}

}  // namespace genudc
