// The Winograd weight transform (winograd_weights_simd.h) for AVX2 + FMA (the portable baseline flags).
// No FP contraction here: see winograd_weights_avx512.cpp.
#pragma GCC optimize("fp-contract=off")
#include "winograd_weights_simd.h"

namespace genudc::winograd_detail {

void winograd_weights_avx2(const WeightsJob& j, float* u) {
  using Weights = WinogradWeights<xsimd::fma3<xsimd::avx2>>;
  const int64_t CoutP = j.CoutP;
  const auto put = [u, CoutP](auto stream) {  // by value: see winograd_weights_avx512.cpp
    return [u, CoutP](int i, int o0, int64_t at, const Weights::B* t) {
      Weights::store<decltype(stream)::value>(u + at + i * CoutP + o0, t[0]);
    };
  };
  if (j.stream)
    Weights::run<1>(j, put(std::true_type()));
  else
    Weights::run<1>(j, put(std::false_type()));
}

}  // namespace genudc::winograd_detail
