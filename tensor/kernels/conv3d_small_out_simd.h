// The backward-weights kernel of layers with at most kSmallOut output channels (conv3d_plan.h:
// SmallOutWgradPlan), fp32, written over the xsimd Arch and instantiated in conv3d_avx512.cpp (its
// tiles hold up to 24 accumulators: AVX-512's 32 registers). A channel-blocked tile would fill
// kSmallOut of its VB output lanes; this one puts VB input channels in a vector instead. (Their
// forward is conv3d_direct.h's, VB positions per vector.)
#pragma once
#include <omp.h>

#include <algorithm>
#include <cstdint>
#include <type_traits>
#include <xsimd/xsimd.hpp>

#include "conv3d_plan.h"
#include "tensor/profiler.h"

namespace genudc::conv3d_detail {

template <class Arch>
struct Conv3dSmallOutSimd {
  using B = xsimd::batch<float, Arch>;
  static constexpr int VB = int(B::size);

  // One output row of SmallOutWgradPlan against the x row of one (kd, kh): acc[s][o] (VB input channels)
  // += sum over ow of gy[o][ow] * x[ow + s], kw = s fused as in wgrad_tile_kw: x position q feeds the
  // taps s through the gy values of position q - s, kept broadcast in a sliding window.
  template <int CO>
  static void small_out_wgrad_row(const float* xr, const float* gr, int64_t gy_o, int OW, B (&acc)[3][CO]) {
    B gb[3][CO];
    auto step = [&](int q, auto lo, auto hi, bool load) {
      for (int sh = 2; sh > 0; --sh)
        for (int o = 0; o < CO; ++o) gb[sh][o] = gb[sh - 1][o];
      if (load)
        for (int o = 0; o < CO; ++o) gb[0][o] = B(gr[o * gy_o + q]);
      const B xv = B::load_aligned(xr + int64_t(q) * VB);
      for (int sh = decltype(lo)::value; sh <= decltype(hi)::value; ++sh)
        for (int o = 0; o < CO; ++o) acc[sh][o] = xsimd::fma(gb[sh][o], xv, acc[sh][o]);
    };
    for_each_kw_window(OW, step);
  }

  // Parallel over (input block, row chunk), each task owning its part (summed into gw by conv3d_fast.cpp).
  template <int CO>
  static void small_out_wgrad_co(const SmallOutWgradPlan& p) {
    const BlockedGrid& x = p.x;
    const int64_t rows = int64_t(x.N) * p.OD * p.OH, part_task = 27 * CO * VB, tasks = int64_t(x.NB) * p.chunks;
    const int64_t gy_o = int64_t(p.OD) * p.OH * p.OW;  // gy channel stride
    const profiler::Region region("conv3d.wgrad");
#pragma omp parallel for schedule(dynamic) firstprivate(region)
    for (int64_t t = 0; t < tasks; ++t) {
      const int chunk = int(t % p.chunks), ib = int(t / p.chunks);
      float* part = p.part + t * part_task;
      std::fill(part, part + part_task, 0.f);
      for (int64_t r = rows * chunk / p.chunks; r < rows * (chunk + 1) / p.chunks; ++r) {
        const int oh = int(r % p.OH), od = int(r / p.OH % p.OD), n = int(r / (int64_t(p.OH) * p.OD));
        const float* gr = p.gy + ((int64_t(n) * p.Cout * p.OD + od) * p.OH + oh) * p.OW;
        const float* xn = x.data + n * x.batch() + ib * x.block();
        for (int kd = 0; kd < 3; ++kd)
          for (int kh = 0; kh < 3; ++kh) {
            float* pt = part + (kd * 3 + kh) * 3 * CO * VB;  // taps (kd, kh, 0..2)
            B acc[3][CO];
            for (int sh = 0; sh < 3; ++sh)
              for (int o = 0; o < CO; ++o) acc[sh][o] = B::load_aligned(pt + (sh * CO + o) * VB);
            small_out_wgrad_row<CO>(xn + ((int64_t(od + kd) * x.Y + oh + kh) * x.X) * VB, gr, gy_o, p.OW, acc);
            for (int sh = 0; sh < 3; ++sh)
              for (int o = 0; o < CO; ++o) acc[sh][o].store_aligned(pt + (sh * CO + o) * VB);
          }
      }
    }
  }

  static void small_out_wgrad(const SmallOutWgradPlan& p) {
    switch (p.Cout) {
      case 1: return small_out_wgrad_co<1>(p);
      case 2: return small_out_wgrad_co<2>(p);
      case 3: return small_out_wgrad_co<3>(p);
      default: return small_out_wgrad_co<4>(p);
    }
  }

};

}  // namespace genudc::conv3d_detail
