// Reference kernels of softmax over the last dim, templated on T (exp_t: exp_fast in float, std::exp
// in double). The float op runs the same loops, parallel over rows, vectorised within a row.
// (GroupNorm's kernels are in tensor/kernels/group_norm.h.)
#pragma once
#include <cmath>
#include <cstdint>

#include "fast_math.h"

namespace genudc {

// x, y: (R, L) rows; y = exp(x - max) / sum
template <class T>
void softmax_fwd_ref(int64_t R, int64_t L, const T* x, T* y) {
#pragma omp parallel for schedule(static) if (R * L > 32768)
  for (int64_t r = 0; r < R; ++r) {
    const T* xr = x + r * L;
    T* yr = y + r * L;
    T m = xr[0];
#pragma omp simd reduction(max : m)
    for (int64_t i = 1; i < L; ++i) m = xr[i] > m ? xr[i] : m;
    double s = 0;
#pragma omp simd reduction(+ : s)
    for (int64_t i = 0; i < L; ++i) {
      yr[i] = exp_t(xr[i] - m);
      s += double(yr[i]);
    }
    const T inv = T(1.0 / s);
#pragma omp simd
    for (int64_t i = 0; i < L; ++i) yr[i] *= inv;
  }
}

// gx += y * (gy - <gy, y>) per row (needs only the output y)
template <class T>
void softmax_bwd_ref(int64_t R, int64_t L, const T* y, const T* gy, T* gx) {
#pragma omp parallel for schedule(static) if (R * L > 32768)
  for (int64_t r = 0; r < R; ++r) {
    const T* yr = y + r * L;
    const T* gr = gy + r * L;
    T* xr = gx + r * L;
    double dot = 0;
#pragma omp simd reduction(+ : dot)
    for (int64_t i = 0; i < L; ++i) dot += double(gr[i]) * double(yr[i]);
#pragma omp simd
    for (int64_t i = 0; i < L; ++i) xr[i] += yr[i] * (gr[i] - T(dot));
  }
}

}  // namespace genudc
