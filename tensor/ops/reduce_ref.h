// Scalar reference kernels of the reductions, templated on T (double for gradient checks).
#pragma once
#include <cstdint>
#include <vector>

#include "../tensor.h"

namespace genudc {

// Flat index into `keep` (the keepdim result shape: reduced extents are 1) of the element of `in` with
// flat index i, straight from the definition.
inline int64_t reduced_index_ref(const Shape& in, const Shape& keep, int64_t i) {
  int64_t rest = i, o = 0, stride = 1;
  for (int d = in.rank - 1; d >= 0; --d) {
    const int64_t idx = rest % in[d];
    rest /= in[d];
    if (keep[d] != 1) o += idx * stride;
    stride *= keep[d];
  }
  return o;
}

// y (keep shape) = sum of x over the dims where keep is 1 (and in is not).
template <class T>
void sum_fwd_ref(const Shape& in, const Shape& keep, const T* x, T* y) {
  for (int64_t o = 0; o < keep.numel(); ++o) y[o] = 0;
  for (int64_t i = 0; i < in.numel(); ++i) y[reduced_index_ref(in, keep, i)] += x[i];
}
template <class T>
void sum_bwd_ref(const Shape& in, const Shape& keep, const T* gy, T* gx) {
  for (int64_t i = 0; i < in.numel(); ++i) gx[i] += gy[reduced_index_ref(in, keep, i)];
}

}  // namespace genudc
