// Point kernels instantiated for AVX2 + FMA. The candidate two-min and the collect step stay scalar
// (the references) on AVX2: it has no masked gather or compress, which the AVX-512 versions use.
#include "point_kernels_drivers.h"
#include "point_kernels_simd.h"

namespace genudc::point_kernels_detail {

const PointKernels& kernels_avx2() {
  using S = PointSimd<xsimd::fma3<xsimd::avx2>>;
  static const PointKernels k{S::distance_row, S::row_two_min, point_kernels_ref().candidates_two_min,
                              point_kernels_ref().collect_below, S::chamfer_minima};
  return k;
}

}  // namespace genudc::point_kernels_detail
