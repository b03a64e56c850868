// The pointwise conv3d kernels of conv3d_pointwise.h, written once over the xsimd Arch and instantiated
// in conv3d_pointwise_avx512.cpp and conv3d_pointwise_avx2.cpp (each TU built with its own flags).
#pragma once
#include <omp.h>

#include <algorithm>
#include <cstdint>
#include <cstring>
#include <type_traits>
#include <xsimd/xsimd.hpp>

#include "conv3d_pointwise.h"
#include "tensor/profiler.h"

namespace genudc::conv3d_detail {

// f(std::integral_constant<int, n>) for a run-time n in 1 .. MAX.
template <int MAX, class F>
inline void with_count(int n, F&& f) {
  if constexpr (MAX > 1) {
    if (n < MAX) return with_count<MAX - 1>(n, f);
  }
  f(std::integral_constant<int, MAX>{});
}

template <class Arch>
struct PointwiseSimd {
  using B = xsimd::batch<float, Arch>;
  static constexpr int VB = int(B::size);
  // Forward tile: MT output rows x NV vectors of voxels (AVX-512: 24 accumulators, 4 voxel vectors and
  // one broadcast of the 32 registers; AVX2: 12, 2 and 1 of 16). Per input channel NV loads and MT
  // broadcasts for MT * NV multiply-adds. Narrow (plan.narrow, AVX-512): 12 rows x 2 vectors, a column
  // of half the voxels (its K rows stay in L1 at 128 or 256 input channels).
  static constexpr int MT = 6, NV = VB == 16 ? 4 : 2, TP = NV * VB;
  static constexpr int kNarrowMt = VB == 16 ? 12 : MT, kNarrowNv = VB == 16 ? 2 : NV;
  // Backward-weights tile: WO output x WC input channels, one vector of voxels each, summed over a chunk.
  static constexpr int WO = VB == 16 ? 4 : 2, WC = 6;
  static_assert(TP <= kPointwiseTile && kPointwiseChunk % VB == 0);
  struct Rows {  // a backward-weights chunk: rows `row` floats apart, ni items, nvec vectors per row
    int64_t row, gy_item, x_item;
    int ni, nvec;
  };

  // out rows m0 .. m0 + R - 1 at TP voxels (rows out_row floats apart) from the K rows of `in`. Accumulating,
  // the old out is added to the finished sum (out + the overwrite's value, bit for bit: the backward-data adds
  // into an existing gradient instead of a separate add, conv3d_bwd_data_adds_last).
  template <int R, int NV>
  static void tile(const PointwisePlan& p, const float* in, int64_t in_row, float* out, int64_t out_row, int m0) {
    B acc[R][NV];
    for (int r = 0; r < R; ++r)
      for (int v = 0; v < NV; ++v) {
        acc[r][v] = B(p.bias && !p.accumulate ? p.bias[m0 + r] : 0.f);
        if (p.accumulate) __builtin_prefetch(out + r * out_row + v * VB, 1);  // on its way while the sums run
      }
    const float* a = p.A + m0 * p.a_row;
    for (int k = 0; k < p.K; ++k) {
      B xv[NV];
      for (int v = 0; v < NV; ++v) xv[v] = B::load_unaligned(in + k * in_row + v * VB);
      for (int r = 0; r < R; ++r) {
        const B ab(a[r * p.a_row + k * p.a_col]);
        for (int v = 0; v < NV; ++v) acc[r][v] = xsimd::fma(ab, xv[v], acc[r][v]);
      }
    }
    for (int r = 0; r < R; ++r)
      for (int v = 0; v < NV; ++v) {
        if (p.accumulate) acc[r][v] += B::load_unaligned(out + r * out_row + v * VB);
        acc[r][v].store_unaligned(out + r * out_row + v * VB);
      }
  }

  // Output rows mb .. me - 1 of one column of NV vectors (MT rows per tile; mb a multiple of MT).
  template <int MT, int NV>
  static void column(const PointwisePlan& p, const float* in, int64_t in_row, float* out, int64_t out_row, int mb,
                     int me) {
    int m0 = mb;
    for (; m0 + MT <= me; m0 += MT) tile<MT, NV>(p, in, in_row, out + m0 * out_row, out_row, m0);
    if (m0 < me)
      with_count<MT>(me - m0, [&](auto r) { tile<decltype(r)::value, NV>(p, in, in_row, out + m0 * out_row, out_row, m0); });
  }

  // The last column of an item, cnt < NV * VB voxels: through zero-padded copies in the thread's scratch.
  template <int MT, int NV>
  static void short_column(const PointwisePlan& p, const float* in, float* out, int cnt, int mb, int me, float* scratch) {
    constexpr int W = NV * VB;
    float* xs = scratch;
    float* os = scratch + int64_t(p.K) * W;
    for (int k = 0; k < p.K; ++k) {
      std::memcpy(xs + k * W, in + k * p.S, cnt * sizeof(float));
      std::fill(xs + k * W + cnt, xs + (k + 1) * W, 0.f);
    }
    if (p.accumulate)
      for (int m = mb; m < me; ++m) std::memcpy(os + m * W, out + m * p.S, cnt * sizeof(float));
    column<MT, NV>(p, xs, W, os, W, mb, me);
    for (int m = mb; m < me; ++m) std::memcpy(out + m * p.S, os + m * W, cnt * sizeof(float));
  }

  // Rows mb .. me - 1 of the column of item n at voxels s0 .. s0 + NV * VB - 1 (or to S; scratch: the thread's).
  template <int MT, int NV>
  static void column_at(const PointwisePlan& p, int64_t n, int64_t s0, int mb, int me, float* scratch) {
    const float* in = p.in + n * p.K * p.S + s0;
    float* out = p.out + n * p.M * p.S + s0;
    if (s0 + NV * VB <= p.S)
      column<MT, NV>(p, in, p.S, out, p.S, mb, me);
    else
      short_column<MT, NV>(p, in, out, int(p.S - s0), mb, me, scratch);
  }
  static float* thread_scratch(const PointwisePlan& p) {
    return p.scratch + omp_get_thread_num() * pointwise_scratch_floats(p.M, p.K);
  }

  // Parallel over (item, column, group of output rows); each task owns its outputs, so the bits do not depend on
  // the split. The rows are split only where there are fewer columns than threads: the paper-64 diffusion
  // U-Net's 4^3 1x1s at batch 1 (64 voxels, one column) had run on one thread while the other waited (180-210 us
  // a 256 -> 768 backward-data; docs/kernels.md "Session 18: the weight packs and the optimizer passes (h183)").
  template <int MT, int NV>
  static void run_columns(const PointwisePlan& p) {
    constexpr int W = NV * VB;
    const int64_t cols = (p.S + W - 1) / W, columns = int64_t(p.N) * cols, threads = omp_get_max_threads();
    const int64_t row_tiles = (p.M + MT - 1) / MT;
    const int64_t groups = columns >= threads ? 1 : std::min(row_tiles, (threads + columns - 1) / columns);
    const int rows = int((row_tiles + groups - 1) / groups) * MT, tasks_per_thread = int(columns * groups / threads);
    const int64_t tasks = columns * groups;
    const int grab = tasks_per_thread >= 16 ? 4 : 1;  // a grab of 4 had given both tasks of 2 to one thread
    const profiler::Region region("conv3d.pointwise");
#pragma omp parallel for schedule(dynamic, grab) firstprivate(region)
    for (int64_t t = 0; t < tasks; ++t) {
      const int64_t c = t / groups;
      const int mb = int(t % groups) * rows;
      column_at<MT, NV>(p, c / cols, (c % cols) * W, mb, std::min(p.M, mb + rows), thread_scratch(p));
    }
  }
  static void run(const PointwisePlan& p) {
    if (p.narrow)
      run_columns<kNarrowMt, kNarrowNv>(p);
    else
      run_columns<MT, NV>(p);
  }

  // part[o][c] (VB lanes, Cin rows of VB floats per o) += sum over ni items and nvec vectors of gy[o] * x[c]
  // (rows `row` floats apart, items gy_item / x_item floats apart).
  template <int RO, int RC>
  static void wgrad_tile(const Rows& r, const float* gy, const float* x, float* part, int Cin) {
    B acc[RO][RC];
    for (int o = 0; o < RO; ++o)
      for (int c = 0; c < RC; ++c) acc[o][c] = B::load_aligned(part + (int64_t(o) * Cin + c) * VB);
    for (int i = 0; i < r.ni; ++i)
      for (int v = 0; v < r.nvec; ++v) {
        B g[RO];
        for (int o = 0; o < RO; ++o) g[o] = B::load_unaligned(gy + i * r.gy_item + o * r.row + v * VB);
        for (int c = 0; c < RC; ++c) {
          const B xv = B::load_unaligned(x + i * r.x_item + c * r.row + v * VB);
          for (int o = 0; o < RO; ++o) acc[o][c] = xsimd::fma(g[o], xv, acc[o][c]);
        }
      }
    for (int o = 0; o < RO; ++o)
      for (int c = 0; c < RC; ++c) acc[o][c].store_aligned(part + (int64_t(o) * Cin + c) * VB);
  }

  // One chunk into part: input tiles outer, so a tile's WC x rows stay in L1 while the gy rows stream
  // from L2.
  static void wgrad_chunk(const PointwiseWgradPlan& p, const Rows& r, const float* gy, const float* x, float* part) {
    for (int c0 = 0; c0 < p.Cin; c0 += WC)
      with_count<WC>(std::min(WC, p.Cin - c0), [&](auto rc) {
        for (int o0 = 0; o0 < p.Cout; o0 += WO)
          with_count<WO>(std::min(WO, p.Cout - o0), [&](auto ro) {
            wgrad_tile<decltype(ro)::value, decltype(rc)::value>(r, gy + o0 * r.row, x + c0 * r.row,
                                                                 part + (int64_t(o0) * p.Cin + c0) * VB, p.Cin);
          });
      });
  }

  // Chunk ch: items n0 .. n0 + ni - 1 at voxels s0 .. s0 + len - 1, in place, or through zero-padded
  // copies (each item's gy rows, then its x rows) when len ends inside a vector.
  static void wgrad_one(const PointwiseWgradPlan& p, int64_t ch, float* part, float* scratch) {
    const int64_t per_item = (p.S + p.chunk - 1) / p.chunk;
    const int64_t n0 = p.items > 1 ? ch * p.items : ch / per_item, s0 = p.items > 1 ? 0 : (ch % per_item) * p.chunk;
    const int ni = int(std::min<int64_t>(p.items, p.N - n0)), len = int(std::min<int64_t>(p.chunk, p.S - s0));
    const float* gy = p.gy + n0 * p.Cout * p.S + s0;
    const float* x = p.x + n0 * p.Cin * p.S + s0;
    if (len % VB == 0)
      return wgrad_chunk(p, Rows{p.S, p.Cout * p.S, p.Cin * p.S, ni, len / VB}, gy, x, part);
    const int padded = (len + VB - 1) / VB * VB, rows = p.Cout + p.Cin;
    for (int i = 0; i < ni; ++i)
      for (int r = 0; r < rows; ++r) {
        const float* src = r < p.Cout ? gy + i * p.Cout * p.S + r * p.S : x + i * p.Cin * p.S + (r - p.Cout) * p.S;
        float* d = scratch + (int64_t(i) * rows + r) * padded;
        std::memcpy(d, src, len * sizeof(float));
        std::fill(d + len, d + padded, 0.f);
      }
    const int64_t item = int64_t(rows) * padded;
    wgrad_chunk(p, Rows{padded, item, item, ni, padded / VB}, scratch, scratch + int64_t(p.Cout) * padded, part);
  }

  // Task t's chunks into its part (zeroed here); after each chunk, data(chunk) (the fused backward's columns).
  template <class Data>
  static void wgrad_task(const PointwiseWgradPlan& p, int t, Data&& data) {
    const int64_t chunks = p.chunks(), part_task = int64_t(p.Cout) * p.Cin * VB;
    float* part = p.part + t * part_task;
    std::fill(part, part + part_task, 0.f);
    float* scratch = p.scratch + omp_get_thread_num() * pointwise_wgrad_scratch_floats(p);
    for (int64_t ch = chunks * t / p.tasks; ch < chunks * (t + 1) / p.tasks; ++ch) {
      wgrad_one(p, ch, part, scratch);
      data(ch);
    }
  }

  static void wgrad(const PointwiseWgradPlan& p, float* gw) {
    {
      const profiler::Region region("conv3d.pointwise_wgrad");
#pragma omp parallel for schedule(dynamic) firstprivate(region)
      for (int t = 0; t < p.tasks; ++t) wgrad_task(p, t, [](int64_t) {});
    }
    wgrad_sum(p, gw);
  }

  // wgrad(wp, gw) and run(dp) (dp the backward-data over the same gy, wp.items = 1) in one pass: each chunk's
  // weight sums, then the gx columns of the chunk's voxels while its gy rows are still in L2 / L3 (gy read from
  // memory once, not twice). The chunks are whole columns of one item: the bits of both, in either order.
  template <int MT, int NV>
  static void wgrad_data(const PointwiseWgradPlan& wp, const PointwisePlan& dp, float* gw) {
    constexpr int W = NV * VB;
    static_assert(kPointwiseChunk % W == 0 && kPointwiseLongChunk % W == 0);
    const int64_t per_item = (wp.S + wp.chunk - 1) / wp.chunk;
    {
      const profiler::Region region("conv3d.pointwise_bwd");
#pragma omp parallel for schedule(dynamic) firstprivate(region)
      for (int t = 0; t < wp.tasks; ++t)
        wgrad_task(wp, t, [&](int64_t ch) {
          const int64_t n = ch / per_item, s0 = (ch % per_item) * wp.chunk, s1 = std::min(wp.S, s0 + wp.chunk);
          float* scratch = thread_scratch(dp);
          for (int64_t s = s0; s < s1; s += W) column_at<MT, NV>(dp, n, s, 0, dp.M, scratch);
        });
    }
    wgrad_sum(wp, gw);
  }
  static void wgrad_and_data(const PointwiseWgradPlan& wp, const PointwisePlan& dp, float* gw) {
    if (dp.narrow)
      wgrad_data<kNarrowMt, kNarrowNv>(wp, dp, gw);
    else
      wgrad_data<MT, NV>(wp, dp, gw);
  }

  // gw[o][c] += the tasks' lanes, tasks in order, then lanes in order
  static void wgrad_sum(const PointwiseWgradPlan& p, float* gw) {
    const int64_t part_task = int64_t(p.Cout) * p.Cin * VB;
    const profiler::Region region("conv3d.pointwise_wgrad_sum");
#pragma omp parallel for schedule(static) firstprivate(region)
    for (int o = 0; o < p.Cout; ++o)
      for (int c = 0; c < p.Cin; ++c) {
        B sum(0.f);
        for (int t = 0; t < p.tasks; ++t) sum += B::load_aligned(p.part + t * part_task + (int64_t(o) * p.Cin + c) * VB);
        alignas(64) float lanes[VB];
        sum.store_aligned(lanes);
        float total = 0.f;
        for (int i = 0; i < VB; ++i) total += lanes[i];
        gw[int64_t(o) * p.Cin + c] += total;
      }
  }
};

}  // namespace genudc::conv3d_detail
