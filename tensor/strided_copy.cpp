#include "tensor/strided_copy.h"

#include <cstring>

#include "tensor/profiler.h"

namespace genudc {

CopyGeom coalesce_copy(const Shape& shape, const std::array<int64_t, kMaxRank>& dst_strides,
                       const std::array<int64_t, kMaxRank>& src_strides) {
  CopyGeom g;
  for (int d = 0; d < shape.rank; ++d) {
    if (shape[d] == 1) continue;
    const int r = g.rank;
    if (r > 0 && g.dst[r - 1] == dst_strides[d] * shape[d] && g.src[r - 1] == src_strides[d] * shape[d]) {
      g.ext[r - 1] *= shape[d];  // the previous (outer) dim and this one walk memory as one
      g.dst[r - 1] = dst_strides[d];
      g.src[r - 1] = src_strides[d];
      continue;
    }
    g.ext[r] = shape[d];
    g.dst[r] = dst_strides[d];
    g.src[r] = src_strides[d];
    ++g.rank;
  }
  return g;
}

namespace {
// Runs row(out, in, length, dst step, src step) over the rows (the innermost coalesced dim) of the
// geometry; large ones in parallel over rows (each row is written by one thread: the same bits).
template <class Row>
void for_each_row(const Shape& shape, float* dst, const std::array<int64_t, kMaxRank>& dst_strides, const float* src,
                  const std::array<int64_t, kMaxRank>& src_strides, Row row_op) {
  const int64_t n = shape.numel();
  if (n == 0) return;
  const CopyGeom g = coalesce_copy(shape, dst_strides, src_strides);
  if (g.rank == 0) return row_op(dst, src, int64_t(1), int64_t(1), int64_t(1));
  const int inner = g.rank - 1;
  const int64_t row = g.ext[inner], rows = n / row;
  const int64_t dstep = g.dst[inner], sstep = g.src[inner];
  const profiler::Region region("tensor.strided");  // the copies and adds of views (concat, slice, contiguous)
#pragma omp parallel for schedule(static) if (n > (1 << 17) && rows > 1) firstprivate(region)
  for (int64_t r = 0; r < rows; ++r) {
    int64_t rest = r, doff = 0, soff = 0;  // row r's offsets: its index over the outer dims, last fastest
    for (int d = inner - 1; d >= 0; --d) {
      const int64_t i = rest % g.ext[d];
      rest /= g.ext[d];
      doff += i * g.dst[d];
      soff += i * g.src[d];
    }
    row_op(dst + doff, src + soff, row, dstep, sstep);
  }
}
}  // namespace

void strided_copy(const Shape& shape, float* dst, const std::array<int64_t, kMaxRank>& dst_strides, const float* src,
                  const std::array<int64_t, kMaxRank>& src_strides) {
  for_each_row(shape, dst, dst_strides, src, src_strides,
               [](float* out, const float* in, int64_t row, int64_t dstep, int64_t sstep) {
                 if (dstep == 1 && sstep == 1) {
                   std::memcpy(out, in, size_t(row) * sizeof(float));
                 } else {
                   for (int64_t j = 0; j < row; ++j) out[j * dstep] = in[j * sstep];
                 }
               });
}

void strided_add(const Shape& shape, float* dst, const std::array<int64_t, kMaxRank>& dst_strides, const float* src,
                 const std::array<int64_t, kMaxRank>& src_strides) {
  for_each_row(shape, dst, dst_strides, src, src_strides,
               [](float* out, const float* in, int64_t row, int64_t dstep, int64_t sstep) {
                 if (dstep == 1 && sstep == 1) {
#pragma omp simd
                   for (int64_t j = 0; j < row; ++j) out[j] += in[j];
                 } else {
                   for (int64_t j = 0; j < row; ++j) out[j * dstep] += in[j * sstep];
                 }
               });
}

}  // namespace genudc
