// Internal to the conv3d dispatchers (conv3d_fast.cpp fp32, conv3d_bf16.cpp bf16): the shapes the
// SIMD kernels take, the NCDHW -> channel-blocked repack, the weight packing, and the plan steps both
// precisions share (gather geometry, backward-weights partial sums). Layouts: conv3d_plan.h.
#pragma once
#include <omp.h>

#include <algorithm>
#include <cstdint>
#include <cstring>

#include "conv3d.h"
#include "conv3d_plan.h"
#include "tensor/profiler.h"
#include "tensor/tensor.h"

namespace genudc::conv3d_detail {

// Items read past the last row by the final tile of a gather (UR <= 16 positions, stride <= 2).
constexpr int64_t kSlackItems = (16 * 2 + 4) * 16;

bool simd_accepts(const Conv3dShape& s);
// 1x1x1, stride 1, no padding: per batch item a GEMM over (channels, voxels), no repacking.
inline bool is_pointwise(const Conv3dShape& s) { return s.K == 1 && s.stride == 1 && s.pad == 0; }

struct Workspace {  // a caching-allocator buffer (4-byte items) and an aligned pointer into it
  Tensor t;
  float* data = nullptr;
  explicit Workspace(int64_t items) : t(Tensor::empty(Shape{std::max<int64_t>(items, 1)})), data(t.data()) {}
};

// src: (N, C, D, H, W) NCDHW  ->  grid (N, ceil(C / CBW), D + 2M, H + 2M, W + 2M, CBW), zero margins
// and channel tails, plus kSlackItems zeros at the end.
BlockedGrid pack_grid(const float* src, int N, int C, int D, int H, int W, int CBW, int M, Workspace& ws);
// The same grid rounded to bf16 while packing (CBW even): (N, NB, Z, Y, X, CBW / 2) channel pairs.
BlockedGridT<Bf16Pair> pack_grid_bf16(const float* src, int N, int C, int D, int H, int W, int CBW, int M,
                                      Workspace& ws);

// The zero cells per side of a gather's source: pad (forward), or for backward-data (transposed) the
// fewest that every tap reaching a destination cell reads inside: max over D, H, W of how far
// (z + pad - k) / stride falls below 0 or past the last output cell (1 for k3 p1 s1|2, 2 for k3 p0 s1).
int gather_margin(const Conv3dShape& s, bool transposed);

// The operands of the bf16 backward-weights: src packed as pack_grid would (CBW any) and paired along
// x while packing, (N, NB, D + 2M, H + 2M, out_X, CBW) items (g[m * step][c], g[m * step + partner][c])
// of the padded row g, a partner past the row zero.
BlockedGridT<Bf16Pair> pack_grid_pairs_x(const float* src, int N, int C, int D, int H, int W, int CBW, int M, int step,
                                         int partner, int out_X, Workspace& ws);

// The source of a gather: x (N, Cin, D, H, W) (forward), or gy (N, Cout, OD, OH, OW) (transposed:
// backward-data), with gather_margin zero cells per side.
BlockedGrid pack_gather_src(const Conv3dShape& s, const float* src, bool transposed, int CBW, Workspace& ws);
BlockedGridT<Bf16Pair> pack_gather_src_bf16(const Conv3dShape& s, const float* src, bool transposed, int CBW,
                                            Workspace& ws);

// wp: (OB, SB, K^3, CBW, VB) with wp[ob][sb][k][c][o] = w[out = ob*VB + o][in = sb*CBW + c][k] (forward)
// or w[in][out][k] (transposed: backward-data, whose outputs are the forward's input channels).
void pack_weights(const Conv3dShape& s, const float* w, bool transposed, int VB, int CBW, int OB, int SB, float* wp);
// The same rounded to bf16 pairs of neighbouring input channels (CBW even): (OB, SB, K^3, CBW / 2, VB)
// items (w[o][c], w[o][c + 1]), c even.
void pack_weights_bf16(const Conv3dShape& s, const float* w, bool transposed, int VB, int CBW, int OB, int SB,
                       Bf16Pair* wp);

// The fields of a gather plan that follow from the shape: OB, taps, margins, destination extents
// (p.src must be set). Forward writes y (+ bias), backward-data (transposed) adds into gx.
template <class T>
void plan_gather(const Conv3dShape& s, bool transposed, int VB, const float* bias, float* dst, GatherPlanT<T>& p) {
  const int n_out = transposed ? s.Cin : s.Cout;
  p.OB = (n_out + VB - 1) / VB, p.K = s.K, p.stride = s.stride, p.pad = s.pad;
  p.margin = gather_margin(s, transposed), p.transposed = transposed;
  p.dst = dst, p.Oc = n_out, p.bias = bias, p.accumulate = transposed;
  p.DZ = transposed ? s.D : s.OD(), p.DY = transposed ? s.H : s.OH(), p.DX = transposed ? s.W : s.OW();
  p.rowbuf_floats = gather_row_floats(VB == 16, p.DX);
}

// Backward-weights with p.x and p.gy packed: per-task partial sums, which run(p) zeroes and fills, then
// gw[oc][ic][k] += their sum over row chunks in a fixed order. The number of chunks depends only on
// the shape (enough tasks for any thread count here), so the result does not depend on the threads.
template <class T, class Run>
void wgrad_with_parts(const Conv3dShape& s, int VB, WgradPlanT<T>& p, Run run, float* gw) {
  constexpr int NOC = kWgradNoc;
  const int KK = s.K * s.K * s.K, OB = p.gy.NB, groups = (OB + NOC - 1) / NOC, CBW = p.x.CBW;
  p.K = s.K, p.stride = s.stride;
  const int64_t rows = int64_t(s.N) * s.OD() * s.OH(), base = int64_t(groups) * p.x.NB;
  p.chunks = int(std::min<int64_t>(rows, std::max<int64_t>(1, (16 + base - 1) / base)));
  const int64_t part_task = int64_t(KK) * CBW * NOC * VB, tasks = base * p.chunks;
  Workspace part_ws(part_task * tasks);
  p.part = part_ws.data;
  run(p);
  // gw[oc][ic][k] += sum over chunks (in order) of part[(group, ib, chunk)][k][c][ol], ol = b * VB + o.
  // Parallel over (group, ib, c): each item owns the gw entries of one input channel and output group
  // and sums its chunks' rows of nob * VB outputs as vectors (part's contiguous axis), then adds them
  // to gw's 27-tap runs; the (oc, ic, k) order before read one float per cache line (35 % of
  // backward-weights at 8^3). Same order over chunks, so the same bits.
  const int64_t items = int64_t(groups) * p.x.NB * CBW;
  const profiler::Region region("conv3d.wgrad_sum");
#pragma omp parallel for schedule(static) firstprivate(region)
  for (int64_t it = 0; it < items; ++it) {
    const int c = int(it % CBW), ib = int(it / CBW % p.x.NB), g = int(it / (int64_t(CBW) * p.x.NB));
    const int ic = ib * CBW + c, nob = std::min(NOC, OB - g * NOC), nol = nob * VB;
    if (ic >= s.Cin) continue;
    const float* part0 = p.part + (int64_t(g) * p.x.NB + ib) * p.chunks * part_task + int64_t(c) * nol;
    const int nout = std::min(nol, s.Cout - g * NOC * VB);  // real output channels of the group
    float sum[NOC * 16];
    for (int k = 0; k < KK; ++k) {
      const float* pk = part0 + int64_t(k) * CBW * nol;
      for (int ol = 0; ol < nol; ++ol) sum[ol] = 0.f;
      for (int ch = 0; ch < p.chunks; ++ch)
        for (int ol = 0; ol < nol; ++ol) sum[ol] += pk[ch * part_task + ol];
      for (int ol = 0; ol < nout; ++ol) gw[(int64_t(g * NOC * VB + ol) * s.Cin + ic) * KK + k] += sum[ol];
    }
  }
}

// gb (Cout) += sum over n and positions of gy
void add_bias_grad(const Conv3dShape& s, const float* gy, float* gb);

}  // namespace genudc::conv3d_detail
