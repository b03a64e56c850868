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
#include "transpose8.h"

namespace genudc::conv3d_detail {

bool simd_accepts(const Conv3dShape& s);
// 1x1x1, stride 1, no padding: per batch item a GEMM over (channels, voxels), no repacking.
inline bool is_pointwise(const Conv3dShape& s) { return s.K == 1 && s.stride == 1 && s.pad == 0; }

struct Workspace {  // a caching-allocator buffer (4-byte items) and an aligned pointer into it
  Tensor t;
  float* data = nullptr;
  explicit Workspace(int64_t items) : t(Tensor::empty(Shape{std::max<int64_t>(items, 1)})), data(t.data()) {}
};

// src: (N, C, D, H, W) NCDHW  ->  grid (N, ceil(C / CBW), D + M.lo + M.hi[0], H + M.lo + M.hi[1],
// W + M.lo + M.hi[2], CBW), zero margins and channel tails, plus kSlackItems zeros at the end. up = 2:
// src is (N, C, D / 2, H / 2, W / 2) (even D, H, W), packed as its nearest 2x upsampling without
// writing that (8x larger) tensor.
BlockedGrid pack_grid(const float* src, int N, int C, int D, int H, int W, int CBW, GridMargins M, Workspace& ws,
                      int up = 1);
// Plane z (margins included) of item n of that grid (g: its geometry, pack_grid's result without data),
// every channel block: block nb at d + nb * g.plane(). f: W * CBW floats of scratch (up = 2). Also declared
// in winograd.h (the Winograd drivers pack their source plane by plane, winograd_simd.h).
void pack_grid_plane(const float* src, int C, int D, int H, int W, const GridMargins& M, const BlockedGrid& g, int n,
                     int z, float* d, float* f, int up);
// One row of it: d[x * CBW + c] = s[c * cs + x] for x < W, c < cnt (also declared in winograd_wgrad.h,
// whose AVX-512 TUs take no inline code from here).
void transpose_row(const float* s, int64_t cs, int W, int cnt, int CBW, float* d);
// The same grid rounded to bf16 while packing (CBW even): (N, NB, Z, Y, X, CBW / 2) channel pairs.
BlockedGridT<Bf16Pair> pack_grid_bf16(const float* src, int N, int C, int D, int H, int W, int CBW, GridMargins M,
                                      Workspace& ws);

// The zero cells of a gather's source that its taps read (also backward-weights' x: the forward's
// taps): forward, lo = pad and hi[d] how far (out - 1) * stride - pad + K - 1 falls past the last input
// cell (k3 p1: 1 at stride 1, 0 at stride 2 with an even extent, 1 with an odd one); backward-data
// (transposed, source gy), how far (z + pad - k) / stride falls below 0 (lo) or past the last output
// cell (hi) over the taps reaching a cell z of x (k3 p1: 1 / 1 at stride 1; at stride 2 lo 0, hi 1 at
// an even extent, 0 at an odd one). Session 13 (docs/kernels.md "stride-2 packing margins"): at
// 64 -> 64 16^3 N = 16 stride 2 the x pack 1.60 -> 1.20 ms, the forward 10.2-11.0 -> 9.7-10.3 ms
// (1 thread, CPU time), the same bits.
GridMargins gather_margins(const Conv3dShape& s, bool transposed);

// The operands of the bf16 backward-weights: src packed as pack_grid would (CBW any) and paired along
// x while packing, (N, NB, D + M.lo + M.hi[0], H + M.lo + M.hi[1], out_X, CBW) items
// (g[m * step][c], g[m * step + partner][c]) of the padded row g, a partner past the row zero.
// AVX-512 only (its pairing step is pair_row_avx512): the bf16 kernels' operands, so where has_avx512_bf16().
BlockedGridT<Bf16Pair> pack_grid_pairs_x(const float* src, int N, int C, int D, int H, int W, int CBW, GridMargins M,
                                         int step, int partner, int out_X, Workspace& ws);
// Its pairing of one padded grid row f (X positions of C floats, conv3d_pack_avx512.cpp): d[m][c] = bf16 pair
// (f[m * step][c], f[m * step + partner][c]) for m < out_X, c < C, a partner past the row zero; 16 pairs a
// vector where C is a multiple of 16. With the AVX2 form (bf16_pairs, 8 a vector) the x pack of 32 -> 32
// 64^3 stride 2 took 3.2-3.4 ms (1 thread; 2.1-2.2 with a plain copy in place of the pairing), with this
// one 2.6-2.8; in the refiner 1 bf16 step 1.82-1.94 -> 1.63-1.79 (docs/kernels.md "Session 17: the paired
// bf16 packs").
void pair_row_avx512(const float* f, int X, int C, int step, int partner, int out_X, Bf16Pair* d);

// The source of a gather: x (N, Cin, D, H, W) (forward), or gy (N, Cout, OD, OH, OW) (transposed:
// backward-data), with gather_margins' zero cells; up as pack_grid (forward only).
BlockedGrid pack_gather_src(const Conv3dShape& s, const float* src, bool transposed, int CBW, Workspace& ws,
                            int up = 1);
// A gather's source packed by its own threads, a window of planes at a time (GatherPlanT::pack_src): the
// geometry pack_gather_src's grid would have (g, data unset) and what pack_src_planes reads.
struct SrcPlanes {
  const float* src;
  int C = 0, D = 0, H = 0, W = 0;
  GridMargins M;
  BlockedGrid g;
  SrcPlanes(const Conv3dShape& s, const float* src, bool transposed, int CBW);
};
// Planes [z0, z0 + nz) (grid coordinates, margins included) of batch item n of that grid into data as a
// grid of zmax planes per channel block, (NB, zmax, Y, X, CBW), then kSlackItems zeros; on the calling
// thread. The same values as pack_gather_src's (fp32, up = 1).
void pack_src_planes(const void* src_planes, int n, int z0, int nz, int zmax, float* data);
BlockedGridT<Bf16Pair> pack_gather_src_bf16(const Conv3dShape& s, const float* src, bool transposed, int CBW,
                                            Workspace& ws);

// wp: (OB, SB, K^3, CBW, VB) with wp[ob][sb][k][c][o] = w[out = ob*VB + o][in = sb*CBW + c][k] (forward)
// or w[in][out][k] (transposed: backward-data, whose outputs are the forward's input channels).
void pack_weights(const Conv3dShape& s, const float* w, bool transposed, int VB, int CBW, int OB, int SB, float* wp);
// A chunk of it at VB = CBW = 16, K = 3 with all 16 x 16 (out, in) pairs real (conv3d_pack_avx512.cpp):
// chunk[k][c][o] = taps[o][c * c_step + k] for k < 27, c, o < 16 (taps[o]: w's taps of output o and input c = 0).
// Through 16 x 16 register transposes, taps 0 .. 15 and 16 .. 26 of 16 outputs at a time: 2 threads,
// SCHED_FIFO bursts, far state, 256 -> 256 (7 MiB) with w out of the caches (after a 128-MiB write), the
// forward's pack 441-461 -> 187-224 us, the transposed (backward-data) 596-698 -> 182-221 us (the 8 x 8
// AVX2 form of pack_weight_chunk before; a memcpy of the same 7 MiB on 1 thread 511 us; docs/kernels.md
// "Session 18: the weight packs and the optimizer passes"). The same bits (a copy).
void pack_weight_chunk16_avx512(const float* const taps[16], int64_t c_step, float* chunk);
// Its bf16 form, pack_weights_bf16's chunk: pairs[k][c2][o] = bf16 pair (taps[o][2 c2 * c_step + k],
// taps[o][(2 c2 + 1) * c_step + k]) for c2 < 8, rounded as bf16_pairs (the same bits), channel by channel
// (the even channel's low halves stored, the odd one's added into them). 2 threads, SCHED_FIFO bursts, far
// state, 256 -> 256 with w out of the caches: forward 317-367 -> 248-265 us, transposed 325-369 -> 232-268
// (the fp32 chunk in scratch, then bf16_pairs before; both channels of a pair held in registers at once,
// 64 vectors: 301-342 and 306-363; docs/kernels.md "Session 18: the weight packs and the optimizer passes").
void pack_weight_pairs16_avx512(const float* const taps[16], int64_t c_step, Bf16Pair* pairs);
// pack_weights' arguments, for a gather whose threads each pack their own copy (GatherPlanT::pack_w):
// pack_weights_serial(this, wp) packs them all on the calling thread.
struct WeightPack {
  Conv3dShape s;
  const float* w;
  bool transposed;
  int VB, CBW, OB, SB;
  int64_t floats() const { return int64_t(OB) * SB * s.K * s.K * s.K * CBW * VB; }
};
void pack_weights_serial(const void* weight_pack, float* wp);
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
  p.margin = gather_margins(s, transposed).lo, p.transposed = transposed;
  p.dst = dst, p.Oc = n_out, p.bias = bias, p.accumulate = transposed;
  p.DZ = transposed ? s.D : s.OD(), p.DY = transposed ? s.H : s.OH(), p.DX = transposed ? s.W : s.OW();
  p.rowbuf_floats = gather_row_floats(VB == 16, p.DX);
}

// gw[oc][ic][k] += sum over chunks of part[(group, ib, chunk)][k][c][b * VB + o] for input channel
// ic = ib * CBW + c and the nob output blocks b of group g (first: the task's chunk 0, chunks part_task
// floats apart; overwrite: gw = 0 + the sum), VB outputs o at a time: each chunk's VB partial sums are
// one contiguous run, added in chunk order from 0 for every output (the same bits), without reading the
// parts one float per cache line. The sums of one (input channel, output block) go through a (KK, VB)
// tile so that gw is written along its rows (KK taps per (oc, ic)), 8 x 8 at a time: written tap by tap,
// VB rows apart, the sums took 17 % of 128 -> 128 16^3 stride-2 backward-weights (1 thread, perf), 7.7 %
// after.
struct WgradSum {
  const Conv3dShape* s;
  int VB, CBW, NB, OB, chunks;
  int64_t part_task;
  float* gw;
  bool overwrite;
  void channel(int g, int ib, int c, const float* first) const {
    constexpr int NOC = kWgradNoc;
    const int KK = s->K * s->K * s->K, nob = std::min(NOC, OB - g * NOC);
    for (int b = 0; b < nob; ++b) {
      float acc[27][16] = {};  // (KK, VB), KK <= 27, VB <= 16
      for (int k = 0; k < KK; ++k)
        for (int ch = 0; ch < chunks; ++ch) {
          const float* run = first + ch * part_task + ((int64_t(k) * CBW + c) * nob + b) * VB;
          for (int o = 0; o < VB; ++o) acc[k][o] += run[o];
        }
      const int oc0 = (g * NOC + b) * VB, ic = ib * CBW + c;
      for (int o0 = 0; o0 < VB; o0 += 8) {  // 8 outputs x 8 taps at a time through an 8x8 transpose
        float* row[8];                      // gw's taps of output oc0 + o0 + j, null past Cout
        for (int j = 0; j < 8; ++j)
          row[j] = oc0 + o0 + j < s->Cout ? gw + (int64_t(oc0 + o0 + j) * s->Cin + ic) * KK : nullptr;
        int k0 = 0;
        if (row[7])
          for (; k0 + 8 <= KK; k0 += 8) {
            __m256 r[8];
            for (int k = 0; k < 8; ++k) r[k] = _mm256_loadu_ps(&acc[k0 + k][o0]);
            transpose8x8(r);  // r[j]: taps k0 .. k0 + 7 of output o0 + j
            for (int j = 0; j < 8; ++j) {
              const __m256 old = overwrite ? _mm256_setzero_ps() : _mm256_loadu_ps(row[j] + k0);
              _mm256_storeu_ps(row[j] + k0, _mm256_add_ps(old, r[j]));
            }
          }
        for (int j = 0; j < 8 && row[j]; ++j)
          for (int k = k0; k < KK; ++k) row[j][k] = (overwrite ? 0.f : row[j][k]) + acc[k][o0 + j];
      }
    }
  }
  // every input channel of block ib (chunks = 1: a task's finished part; WgradPlanT::store_part)
  static void task(const void* ctx, int g, int ib, const float* part) {
    const WgradSum& sum = *static_cast<const WgradSum*>(ctx);
    const int cnt = std::min(sum.CBW, sum.s->Cin - ib * sum.CBW);
    for (int c = 0; c < cnt; ++c) sum.channel(g, ib, c, part);
  }
};

// Backward-weights with p.x and p.gy packed: per-task partial sums, which run(p) zeroes and fills, then
// gw[oc][ic][k] += their sum over row chunks in a fixed order (overwrite: gw = 0 + the sum, the bits of
// adding it to a zeroed gw, without reading gw). The number of chunks depends only on the shape (enough
// tasks for any thread count here), so the result does not depend on the threads. With one chunk (from
// 16 (output group, input block) tasks: 128 -> 128 and wider, 128 -> 64) each task's part is its thread's
// scratch, stored to gw as the task ends (WgradPlanT::store_part) while it is in L2, the same bits: a
// part workspace the size of gw (7 MiB at 256 -> 256) was written and read back, and the sum over it, a
// separate pass, took 0.4-0.6 ms a call at 256 -> 256 4^3 N = 1 (paper-64 diffusion batch-1 step, far
// state; docs/kernels.md "Session 17: the diffusion step at batch 1").
template <class T, class Run>
void wgrad_with_parts(const Conv3dShape& s, int VB, WgradPlanT<T>& p, Run run, float* gw, bool overwrite = false) {
  constexpr int NOC = kWgradNoc;
  const int KK = s.K * s.K * s.K, OB = p.gy.NB, groups = (OB + NOC - 1) / NOC, CBW = p.x.CBW, NB = p.x.NB;
  p.K = s.K, p.stride = s.stride, p.pad = s.pad;
  const int64_t rows = int64_t(s.N) * s.OD() * s.OH(), base = int64_t(groups) * NB;
  p.chunks = int(std::min<int64_t>(rows, std::max<int64_t>(1, (16 + base - 1) / base)));
  const int64_t part_task = int64_t(KK) * CBW * NOC * VB, tasks = base * p.chunks;
  const WgradSum sum{&s, VB, CBW, NB, OB, p.chunks, part_task, gw, overwrite};
  if (p.chunks == 1) {
    p.store_part = WgradSum::task, p.store_ctx = &sum;
    return run(p);
  }
  Workspace part_ws(part_task * tasks);
  p.part = part_ws.data;
  run(p);
  const profiler::Region region("conv3d.wgrad_sum");
#pragma omp parallel for collapse(3) schedule(static) firstprivate(region)
  for (int g = 0; g < groups; ++g)
    for (int ib = 0; ib < NB; ++ib)
      for (int c = 0; c < CBW; ++c)
        if (c < std::min(CBW, s.Cin - ib * CBW)) sum.channel(g, ib, c, p.part + (int64_t(g) * NB + ib) * p.chunks * part_task);
}

// sum of x[0..n): 32 float partial sums (a fixed order: the same bits for any thread count), added in double
float sum_floats(const float* x, int64_t n);
// gb (Cout) += sum over n and positions of gy
void add_bias_grad(const Conv3dShape& s, const float* gy, float* gb);

}  // namespace genudc::conv3d_detail
