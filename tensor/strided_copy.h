// Copies between strided float geometries (Tensor::copy_, to_vector, contiguous): the views of concat,
// its backward and the q/k/v channel slices of attention at batch > 1.
#pragma once
#include <array>
#include <cstdint>

#include "tensor/tensor.h"

namespace genudc {

// A strided geometry with its dims coalesced: extent-1 dims dropped, and adjacent dims merged where
// both dst and src walk them as one (stride[d] == stride[d + 1] * extent[d + 1] on both sides).
// (N, C, S) channel slices of two (N, 2C, S) tensors become 2 dims, (N, C*S), with unit inner strides.
struct CopyGeom {
  int rank = 0;  // 0: a single element
  std::array<int64_t, kMaxRank> ext{}, dst{}, src{};
};
CopyGeom coalesce_copy(const Shape& shape, const std::array<int64_t, kMaxRank>& dst_strides,
                       const std::array<int64_t, kMaxRank>& src_strides);

// dst[geometry] = src[geometry], element for element in logical order; dst and src must not overlap.
// Rows (the innermost coalesced dim) are memcpy'd when both are unit-stride there; large copies run
// in parallel over rows (any order gives the same bits: it is a copy).
void strided_copy(const Shape& shape, float* dst, const std::array<int64_t, kMaxRank>& dst_strides, const float* src,
                  const std::array<int64_t, kMaxRank>& src_strides);
// dst[geometry] += src[geometry] (the same walk as strided_copy; dst and src must not overlap).
void strided_add(const Shape& shape, float* dst, const std::array<int64_t, kMaxRank>& dst_strides, const float* src,
                 const std::array<int64_t, kMaxRank>& src_strides);

}  // namespace genudc
