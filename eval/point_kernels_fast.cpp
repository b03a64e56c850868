// point_kernels(Isa): the table of one ISA's kernels.
#include "point_kernels.h"
#include "point_kernels_drivers.h"

namespace genudc {

const PointKernels& point_kernels(Isa isa) {
  return isa == Isa::avx512 ? point_kernels_detail::kernels_avx512() : point_kernels_detail::kernels_avx2();
}

}  // namespace genudc
