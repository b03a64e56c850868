// The Winograd weight transform (winograd_weights_simd.h) for AVX-512 (this TU is built with the
// AVX-512 flags), fp32; the bf16 pairs: winograd_weights_avx512bf16.cpp.
// No FP contraction here: G's products by 1/2 feed the next axis's sums, and fused into them they
// would round differently where a product is a denormal (the old scalar transform never fused them).
#pragma GCC optimize("fp-contract=off")
#include "winograd_weights_simd.h"

namespace genudc::winograd_detail {

using Weights512 = WinogradWeights<xsimd::avx512bw>;
using B512 = Weights512::B;

// The stores' targets by value: through references, every vector store (which may alias anything)
// made the compiler reload them.
void winograd_weights_avx512(const WeightsJob& j, float* u) {
  const int64_t CoutP = j.CoutP;
  const auto put = [u, CoutP](auto stream) {
    return [u, CoutP](int i, int o0, int64_t at, const B512* t) {
      Weights512::store<decltype(stream)::value>(u + at + i * CoutP + o0, t[0]);
    };
  };
  if (j.stream)
    Weights512::run<1>(j, put(std::true_type()));
  else
    Weights512::run<1>(j, put(std::false_type()));
}

}  // namespace genudc::winograd_detail
