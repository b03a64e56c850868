// The bf16 tile operations of the conv3d drivers (conv3d_simd.h): one vdpbf16ps per (item, VB
// outputs), i.e. acc[o] += x.lo * w[o].lo + x.hi * w[o].hi with fp32 accumulation. Only
// conv3d_avx512bf16.cpp (built with -mavx512bf16) includes this.
#pragma once
#include <immintrin.h>

#include "conv3d_simd.h"

namespace genudc::conv3d_detail {

template <>
struct TileOps<xsimd::avx512bw, Bf16Pair> {
  using B = xsimd::batch<float, xsimd::avx512bw>;
  using V = __m512bh;  // 16 bf16 pairs
  static constexpr int kPositionsPerGyItem = 2;  // backward-weights: gy items pair two positions
  static constexpr int kChannelsPerItem = 2;     // gather: source items pair two input channels
  static V load(const Bf16Pair* p) { return reinterpret_cast<V>(_mm512_load_si512(p)); }
  static V bcast(const Bf16Pair* p) { return reinterpret_cast<V>(_mm512_set1_epi32(int(*p))); }
  static B madd(V x, V w, B acc) { return B(_mm512_dpbf16_ps(acc, x, w)); }
};

}  // namespace genudc::conv3d_detail
