// The backward-weights of layers with at most kSmallOut output channels (SmallOutWgradPlan, conv3d_plan.h)
// in bf16 (AVX512-BF16): the fp32 kernel's roles (conv3d_small_out_simd.h: 16 input channels in the lanes,
// gy broadcast, the kw taps sharing each x vector) with the positions in pairs. Per output row and (kd, kh)
// the x row's positions (2j, 2j + 1) are rounded into one vector of 16 channel pairs, and one vdpbf16ps with
// the broadcast gy pair (gy[o][2j - kw], gy[o][2j + 1 - kw]) adds 2 positions to gw[o][c][kd, kh, kw]: 3 Cout
// instructions per 2 positions where the fp32 kernel runs 6 Cout FMAs. x comes from the fp32 pack
// (pack_grid, 16 channels innermost, rounded here: a paired pack cost more than these products save, session
// 16's pack_grid_pairs_x); gy's pairs are made per output row (Cout rows of OW + 4 pairs, zero past the
// row). Tasks, parts and their fixed-order sum are the fp32 kernel's: the bits do not depend on the thread
// count.
#include <immintrin.h>
#include <omp.h>

#include <algorithm>
#include <cstdint>

#include "bf16.h"
#include "bf16_avx512.h"
#include "conv3d_plan.h"
#include "tensor/profiler.h"

namespace genudc::conv3d_detail {

namespace {

constexpr int kLanes = 16;

// gp[o][i] = (gy[o][i - 2], gy[o][i - 1]) rounded, 0 outside 0 .. OW - 1, for i in 0 .. OW + 3: x positions
// (2j, 2j + 1) meet gy positions (2j - kw, 2j + 1 - kw) at gp[o][2j + 2 - kw]. Through f, a zero-padded
// copy of the row (gy[o][k - 2] at k).
template <int CO>
void gy_pairs(const float* gr, int64_t gy_o, int OW, float* f, uint32_t* gp) {
  const int n = OW + 4;
  std::fill(f, f + n + kLanes, 0.f);
  for (int o = 0; o < CO; ++o) {
    std::copy(gr + o * gy_o, gr + o * gy_o + OW, f + 2);
    for (int i = 0; i < n; i += kLanes) {
      const __mmask16 m = __mmask16(n - i >= kLanes ? 0xffffu : (1u << (n - i)) - 1u);
      _mm512_mask_storeu_epi32(gp + int64_t(o) * n + i, m, bf16_pairs16(f + i, f + i + 1, m));
    }
  }
}

// acc[kw][o] += the x row (X = OW + 2 positions of 16 channels) against gy's pairs, 2 positions at a time,
// even and odd pairs into their own sums (two dependency chains), added at the end.
template <int CO>
void row(const float* xr, int X, const uint32_t* gp, int OW, __m512 (&acc)[3][CO]) {
  __m512 odd[3][CO];
  for (int kw = 0; kw < 3; ++kw)
    for (int o = 0; o < CO; ++o) odd[kw][o] = _mm512_setzero_ps();
  auto step = [&](int j, __m512(&a)[3][CO]) {
    const __m512 lo = _mm512_load_ps(xr + int64_t(2 * j) * kLanes);
    const __m512 hi = 2 * j + 1 < X ? _mm512_load_ps(xr + int64_t(2 * j + 1) * kLanes) : _mm512_setzero_ps();
    const __m512bh xp = reinterpret_cast<__m512bh>(bf16_pairs_ne2(lo, hi));
    for (int kw = 0; kw < 3; ++kw)
      for (int o = 0; o < CO; ++o) {
        const __m512i g = _mm512_set1_epi32(int(gp[int64_t(o) * (OW + 4) + 2 * j + 2 - kw]));
        a[kw][o] = _mm512_dpbf16_ps(a[kw][o], xp, reinterpret_cast<__m512bh>(g));
      }
  };
  const int pairs = (X + 1) / 2;
  int j = 0;
  for (; j + 1 < pairs; j += 2) {
    step(j, acc);
    step(j + 1, odd);
  }
  if (j < pairs) step(j, acc);
  for (int kw = 0; kw < 3; ++kw)
    for (int o = 0; o < CO; ++o) acc[kw][o] = _mm512_add_ps(acc[kw][o], odd[kw][o]);
}

template <int CO>
void wgrad_co(const SmallOutWgradPlan& p) {
  const BlockedGrid& x = p.x;
  const int64_t rows = int64_t(x.N) * p.OD * p.OH, part_task = 27 * CO * kLanes, tasks = int64_t(x.NB) * p.chunks;
  const int64_t gy_o = int64_t(p.OD) * p.OH * p.OW;  // gy channel stride
  const profiler::Region region("conv3d.wgrad_bf16");
#pragma omp parallel for schedule(dynamic) firstprivate(region)
  for (int64_t t = 0; t < tasks; ++t) {
    const int chunk = int(t % p.chunks), ib = int(t / p.chunks);
    float* part = p.part + t * part_task;
    std::fill(part, part + part_task, 0.f);
    uint32_t* gp = p.gy_pairs + int64_t(omp_get_thread_num()) * small_out_pairs_floats(p);
    float* f = reinterpret_cast<float*>(gp + CO * (p.OW + 4));
    for (int64_t r = rows * chunk / p.chunks; r < rows * (chunk + 1) / p.chunks; ++r) {
      const int oh = int(r % p.OH), od = int(r / p.OH % p.OD), n = int(r / (int64_t(p.OH) * p.OD));
      gy_pairs<CO>(p.gy + ((int64_t(n) * p.Cout * p.OD + od) * p.OH + oh) * p.OW, gy_o, p.OW, f, gp);
      const float* xn = x.data + n * x.batch() + ib * x.block();
      for (int kd = 0; kd < 3; ++kd)
        for (int kh = 0; kh < 3; ++kh) {
          float* pt = part + (kd * 3 + kh) * 3 * CO * kLanes;  // taps (kd, kh, 0..2)
          __m512 acc[3][CO];
          for (int kw = 0; kw < 3; ++kw)
            for (int o = 0; o < CO; ++o) acc[kw][o] = _mm512_load_ps(pt + (kw * CO + o) * kLanes);
          row<CO>(xn + ((int64_t(od + kd) * x.Y + oh + kh) * x.X) * kLanes, x.X, gp, p.OW, acc);
          for (int kw = 0; kw < 3; ++kw)
            for (int o = 0; o < CO; ++o) _mm512_store_ps(pt + (kw * CO + o) * kLanes, acc[kw][o]);
        }
    }
  }
}

}  // namespace

void conv3d_small_out_wgrad_avx512bf16(const SmallOutWgradPlan& p) {
  switch (p.Cout) {
    case 1: return wgrad_co<1>(p);
    case 2: return wgrad_co<2>(p);
    case 3: return wgrad_co<3>(p);
    default: return wgrad_co<4>(p);
  }
}

}  // namespace genudc::conv3d_detail
