// The per-ISA kernel tables of point_kernels.h (point_kernels_avx2.cpp, point_kernels_avx512.cpp),
// chosen by point_kernels(Isa) in point_kernels_fast.cpp.
#pragma once
#include "point_kernels.h"

namespace genudc::point_kernels_detail {
const PointKernels& kernels_avx2();
const PointKernels& kernels_avx512();
}  // namespace genudc::point_kernels_detail
