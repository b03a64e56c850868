// conv3d SIMD drivers (the gather: forward and backward-data; backward-weights in conv3d_wgrad_simd.h),
// written once over the xsimd Arch and the item type T, and instantiated in
// conv3d_avx512.cpp and conv3d_avx2.cpp (T = float) and conv3d_avx512bf16.cpp (T = Bf16Pair), each
// TU built with its own flags. Everything here is a template over (Arch, T), so the instantiations
// never share a symbol. Buffers and layouts: conv3d_plan.h. The one multiply-add of the tiles comes
// from TileOps<Arch, T>: an fp32 FMA here, vdpbf16ps in conv3d_bf16_simd.h.
#pragma once
#include <omp.h>

#include <algorithm>
#include <cstdint>
#include <limits>
#include <type_traits>
#include <xsimd/xsimd.hpp>

#include "conv3d_plan.h"
#include "tensor/cpu.h"
#include "tensor/profiler.h"
#include "thread_scratch.h"
#include "transpose8.h"

namespace genudc::conv3d_detail {

// The tiles' operations on items T: load VB weights (or gradients), broadcast one source item, and
// acc += x * w over the item (one float, or a bf16 pair: 2 products per lane).
template <class Arch, class T>
struct TileOps;

template <class Arch>
struct TileOps<Arch, float> {
  using B = xsimd::batch<float, Arch>;
  using V = B;
  static constexpr int kPositionsPerGyItem = 1;  // backward-weights: output positions per gy item
  static constexpr int kChannelsPerItem = 1;     // gather: input channels per source item
  static V load(const float* p) { return B::load_aligned(p); }
  static V bcast(const float* p) { return B(*p); }
  static B madd(V x, V w, B acc) { return xsimd::fma(x, w, acc); }
};

template <class Arch, class T = float>
struct Conv3dSimd {
  using B = xsimd::batch<float, Arch>;
  using Ops = TileOps<Arch, T>;
  using V = typename Ops::V;
  static constexpr int VB = int(B::size);
  static constexpr int kUr2 = VB == 16 ? 8 : 6;   // positions per tile with 2 output blocks
  static constexpr int kUr1 = VB == 16 ? 16 : 12; // positions per tile with 1 output block
  // Items of a full source block (VB channels): the block width of every layer with C >= VB.
  static constexpr int kFullCbw = VB / Ops::kChannelsPerItem;
  // The kw-fused tiles (gather_tile_kw, wgrad_tile_kw): fp32 on AVX-512, whose 32 registers hold their
  // 3 weight (or gradient) vectors per output block beside the accumulators.
  static constexpr bool kKwFusion = std::is_same_v<T, float> && VB == 16;

  // One register tile over one source block and a group of taps (one kd): acc[j][b] (VB outputs of
  // block b at position j) = sum over taps and channel items of src[j * jstep + c] * w[b][c], added
  // to what `out` holds unless `first`. out: (UR, NOC, VB). CB > 0: a full block (CBW = CB) and
  // jstep = JSM * CB, known at compile time, so the channel loop unrolls and every source and weight
  // address of a tap is its base plus a constant; CB = 0: CBW and jstep as given (channel tails, Cin = 3).
  // NCDHW (a full block; GatherPlanT::src_channel): channel c at c * cstride, jstep = JSM, and with
  // skip0 the first tap (kw = 0 of the row's first tile, whose position 0 reads x = -1) skips position 0.
  template <int UR, int NOC, int CB = 0, int JSM = 1, bool NCDHW = false>
  static void gather_tile(const T* xs0, const T* ws0, int64_t w_ob, int CBW_rt, int ntaps,
                          const int64_t* src_off, const int64_t* w_off, int64_t jstep_rt, bool first, float* out,
                          int64_t cstride = 1, bool skip0 = false) {
    const int CBW = CB > 0 ? CB : CBW_rt;
    const int64_t jstep = CB > 0 ? int64_t(JSM) * (NCDHW ? 1 : CB) : jstep_rt;
    B acc[UR][NOC];
    for (int j = 0; j < UR; ++j)
      for (int b = 0; b < NOC; ++b) acc[j][b] = first ? B(0.f) : B::load_aligned(out + (j * NOC + b) * VB);
    for (int t = 0; t < ntaps; ++t) {
      const T* xs = xs0 + src_off[t];
      const T* ws[NOC];
      for (int b = 0; b < NOC; ++b) ws[b] = ws0 + w_off[t] + b * w_ob;
      const int j0 = NCDHW && skip0 && t == 0;
#pragma GCC unroll 16
      for (int c = 0; c < CBW; ++c) {
        V w_oc[NOC];
        for (int b = 0; b < NOC; ++b) w_oc[b] = Ops::load(ws[b] + c * VB);
        for (int j = 0; j < UR; ++j) {
          if (NCDHW && j < j0) continue;
          const V x_bcast = Ops::bcast(xs + j * jstep + (NCDHW ? c * cstride : c));
          for (int b = 0; b < NOC; ++b) acc[j][b] = Ops::madd(x_bcast, w_oc[b], acc[j][b]);
        }
      }
    }
    for (int j = 0; j < UR; ++j)
      for (int b = 0; b < NOC; ++b) acc[j][b].store_aligned(out + (j * NOC + b) * VB);
  }

  // The tile of gather_tile for stride-1 rows of a 3-wide kernel, the three kw taps of each kh fused:
  // the taps come in triples of consecutive source offsets (src_off[3m] + s * CB, weights w_off[3m + s],
  // s = 0, 1, 2), so source position q of a triple feeds destination positions q - s through the weights
  // of shift s, and one broadcast serves three multiply-adds: per channel item 3 * NOC weight loads and
  // UR + 2 broadcasts for 3 * UR * NOC multiply-adds, instead of NOC loads and UR broadcasts for UR * NOC
  // (with NOC = 1, the 16-channel layers, about one load per multiply-add). CB: items per position.
  template <int UR, int NOC, int CB>
  static void gather_tile_kw(const T* xs0, const T* ws0, int64_t w_ob, int CBW_rt, int ntaps, const int64_t* src_off,
                             const int64_t* w_off, bool first, float* out) {
    const int CBW = CB > 0 ? CB : CBW_rt;  // CB = 0: channel tails, Cin = 3
    B acc[UR][NOC];
    for (int j = 0; j < UR; ++j)
      for (int b = 0; b < NOC; ++b) acc[j][b] = first ? B(0.f) : B::load_aligned(out + (j * NOC + b) * VB);
    for (int m = 0; m < ntaps; m += 3) {
      const T* xs = xs0 + src_off[m];
      const T* ws = ws0 + w_off[m];
      const int64_t w_shift[3] = {0, w_off[m + 1] - w_off[m], w_off[m + 2] - w_off[m]};
#pragma GCC unroll 4
      for (int c = 0; c < CBW; ++c) {
        V w_oc[3][NOC];
        for (int sh = 0; sh < 3; ++sh)
          for (int b = 0; b < NOC; ++b) w_oc[sh][b] = Ops::load(ws + w_shift[sh] + b * w_ob + c * VB);
#pragma GCC unroll 32
        for (int q = 0; q < UR + 2; ++q) {
          const V x_bcast = Ops::bcast(xs + q * CBW + c);
#pragma GCC unroll 3
          for (int sh = 0; sh < 3; ++sh) {
            const int j = q - sh;
            if (j < 0 || j >= UR) continue;
            for (int b = 0; b < NOC; ++b) acc[j][b] = Ops::madd(x_bcast, w_oc[sh][b], acc[j][b]);
          }
        }
      }
    }
    for (int j = 0; j < UR; ++j)
      for (int b = 0; b < NOC; ++b) acc[j][b].store_aligned(out + (j * NOC + b) * VB);
  }

  // The tile of gather_tile for stride-2 rows of a 3-wide kernel, with pairs of taps fused: span[t] = 2
  // marks taps t, t + 1 whose sources are one destination step apart (src_off[t + 1] = src_off[t] +
  // jstep: kw = 0, 2 of the forward, kw = 2, 0 of backward-data's odd x positions), so the source item at
  // step q feeds destination q through tap t and q - 1 through tap t + 1: per channel item of a pair
  // 2 * NOC weight loads and UR + 1 broadcasts for 2 * UR * NOC multiply-adds instead of 2 * UR
  // broadcasts (span 1: a tap as gather_tile's). A full block (CB items), jstep = JSM * CB.
  template <int UR, int NOC, int CB, int JSM>
  static void gather_tile_pairs(const T* xs0, const T* ws0, int64_t w_ob, int ntaps, const int64_t* src_off,
                                const int64_t* w_off, const int8_t* span, bool first, float* out) {
    constexpr int64_t jstep = int64_t(JSM) * CB;
    B acc[UR][NOC];
    for (int j = 0; j < UR; ++j)
      for (int b = 0; b < NOC; ++b) acc[j][b] = first ? B(0.f) : B::load_aligned(out + (j * NOC + b) * VB);
    for (int t = 0; t < ntaps; t += span[t]) {
      const T* xs = xs0 + src_off[t];
      const T* ws = ws0 + w_off[t];
      if (span[t] == 2) {
        const int64_t w1 = w_off[t + 1] - w_off[t];
#pragma GCC unroll 4
        for (int c = 0; c < CB; ++c) {
          V w_oc[2][NOC];
          for (int b = 0; b < NOC; ++b)
            w_oc[0][b] = Ops::load(ws + b * w_ob + c * VB), w_oc[1][b] = Ops::load(ws + w1 + b * w_ob + c * VB);
#pragma GCC unroll 17
          for (int q = 0; q <= UR; ++q) {
            const V x_bcast = Ops::bcast(xs + q * jstep + c);
            if (q < UR)
              for (int b = 0; b < NOC; ++b) acc[q][b] = Ops::madd(x_bcast, w_oc[0][b], acc[q][b]);
            if (q > 0)
              for (int b = 0; b < NOC; ++b) acc[q - 1][b] = Ops::madd(x_bcast, w_oc[1][b], acc[q - 1][b]);
          }
        }
      } else {
#pragma GCC unroll 16
        for (int c = 0; c < CB; ++c) {
          V w_oc[NOC];
          for (int b = 0; b < NOC; ++b) w_oc[b] = Ops::load(ws + b * w_ob + c * VB);
          for (int j = 0; j < UR; ++j) {
            const V x_bcast = Ops::bcast(xs + j * jstep + c);
            for (int b = 0; b < NOC; ++b) acc[j][b] = Ops::madd(x_bcast, w_oc[b], acc[j][b]);
          }
        }
      }
    }
    for (int j = 0; j < UR; ++j)
      for (int b = 0; b < NOC; ++b) acc[j][b].store_aligned(out + (j * NOC + b) * VB);
  }

  // gather_tile with the block width and source step fixed at compile time where they are the full
  // block's (every layer with C >= VB), else the generic tile; `kw_triples`: the taps come in triples
  // for gather_tile_kw (stride-1 rows, fp32 on AVX-512); `span`: in pairs for gather_tile_pairs (stride 2,
  // full blocks, fp32 on AVX-512), or null. The pairs only with one output block: 1 thread, CPU time,
  // against gather_tile: 16 -> 16 32^3 N = 4 forward 1.72 -> 1.59-1.65 ms, backward-data 2.53 -> 2.33 ms;
  // with 2 blocks 32 -> 32 64^3 forward 11.8 -> 15-17 ms, 64 -> 64 32^3 4.7 -> 5.0 ms.
  template <int UR, int NOC>
  static void gather_tile_any(const T* xs0, const T* ws0, int64_t w_ob, int CBW, int ntaps, const int64_t* src_off,
                              const int64_t* w_off, int64_t jstep, bool first, float* out, bool kw_triples,
                              const int8_t* span) {
    if constexpr (kKwFusion && NOC == 1) {
      if (span && jstep == 2 * kFullCbw)
        return gather_tile_pairs<UR, NOC, kFullCbw, 2>(xs0, ws0, w_ob, ntaps, src_off, w_off, span, first, out);
      if (span && jstep == kFullCbw)
        return gather_tile_pairs<UR, NOC, kFullCbw, 1>(xs0, ws0, w_ob, ntaps, src_off, w_off, span, first, out);
    }
    if constexpr (kKwFusion && NOC == 1) {
      if (kw_triples && CBW == kFullCbw && jstep == kFullCbw)
        return gather_tile_kw<UR, NOC, kFullCbw>(xs0, ws0, w_ob, CBW, ntaps, src_off, w_off, first, out);
      if (kw_triples && CBW == kFullCbw / 2 && jstep == kFullCbw / 2)
        return gather_tile_kw<UR, NOC, kFullCbw / 2>(xs0, ws0, w_ob, CBW, ntaps, src_off, w_off, first, out);
      if (kw_triples && jstep == CBW)
        return gather_tile_kw<UR, NOC, 0>(xs0, ws0, w_ob, CBW, ntaps, src_off, w_off, first, out);
    }
    if (CBW == kFullCbw && jstep == kFullCbw)
      gather_tile<UR, NOC, kFullCbw, 1>(xs0, ws0, w_ob, CBW, ntaps, src_off, w_off, jstep, first, out);
    else if (CBW == kFullCbw && jstep == 2 * kFullCbw)
      gather_tile<UR, NOC, kFullCbw, 2>(xs0, ws0, w_ob, CBW, ntaps, src_off, w_off, jstep, first, out);
    else
      gather_tile<UR, NOC>(xs0, ws0, w_ob, CBW, ntaps, src_off, w_off, jstep, first, out);
  }

  // The taps of one (kd, kh) (at most 3) reordered for gather_tile_pairs: two whose sources are one
  // destination step apart first, as a pair (span 2), the one left after them.
  static void pair_taps(int64_t* src_off, int64_t* w_off, int8_t* span, int n, int64_t jstep) {
    for (int a = 0; a < n; ++a)
      for (int b = 0; b < n; ++b)
        if (src_off[b] == src_off[a] + jstep) {
          const int64_t s0[2] = {src_off[a], src_off[b]}, w0[2] = {w_off[a], w_off[b]};
          int m = 2;
          for (int t = 0; t < n; ++t)  // the rest keep their order after the pair
            if (t != a && t != b) src_off[m] = src_off[t], w_off[m] = w_off[t], ++m;
          src_off[0] = s0[0], src_off[1] = s0[1], w_off[0] = w0[0], w_off[1] = w0[1];
          span[0] = 2;
          return;
        }
  }

  // Source coordinate of destination coordinate d through tap k, or -1 when the tap skips d
  // (bwd_data with stride 2: only taps with (d + P - k) % s == 0 reach d). Margins included.
  static int src_coord(const GatherPlanT<T>& p, int d, int k) {
    if (!p.transposed) return d * p.stride - p.pad + k + p.margin;
    const int t = d + p.pad - k;
    if (((t % p.stride) + p.stride) % p.stride != 0) return -1;
    return t / p.stride + p.margin;  // exact division (t may be negative)
  }

  // Destination rows (n, blocks ob0 .. ob0+NOC-1, z, y, y + ystep, .., y + (nrows-1) * ystep) into
  // rowbuf, then a transposing store into NCDHW (+ bias, or += when accumulating). Loop order: source
  // block, kd (one_tile_rows: kd, kh), row, x tile, so the weights of one (block, kd) (NOC x 9 x CBW x VB floats, 18 KiB on
  // AVX-512 with NOC = 2) stay in L1 across nrows rows, which need the same taps: ystep = 1, or for
  // backward-data with stride 2 (row parities have their own taps) ystep = 2, whose destination rows
  // read consecutive source rows. That pass's x positions of one parity (class) share their taps too:
  // each class fills its own part of a row's rowbuf, (class, position / classes, NOC, VB), and the store
  // interleaves them.
  template <int UR, int NOC>
  static void gather_rows(const GatherPlanT<T>& p, int n, int ob0, int z, int y, int nrows, int ystep, float* rowbuf,
                          int nplanes = 1) {
    const int K = p.K, CBW = p.src.CBW, s = p.stride;
    const int classes = p.transposed ? s : 1;  // bwd_data: x positions of one parity share their taps
    const int64_t src_block = p.src.block(), w_block = int64_t(K) * K * K * CBW * VB, w_ob = w_block * p.src.NB;
    const T* src_n = p.src.data + (n - p.src_n0) * p.src.batch();
    const T* w = p.w + ob0 * w_ob;
    // ncdhw: the forward reads x itself (GatherPlanT::src_channel, one_tile_rows). The tap lists keep
    // the taps that read the border (source -1: kd, kh = 0 at plane, row 0; kw = 0 at position 0) and
    // each row and tile skips them: the packed copy's zero margins added nothing there (acc + 0 * w =
    // acc for finite w; acc starts at +0), so the same bits
    const bool ncdhw = kKwFusion && p.src_channel > 0;
    const int64_t item = ncdhw ? 1 : CBW;  // source items per position
    const int64_t jstep = p.transposed ? CBW : int64_t(s) * item;  // source items per destination step
    const int64_t src_row = (p.transposed ? 1 : s) * int64_t(p.src.X) * item;  // source items per row of the pass
    // nplanes > 1 (forward only, whose taps are the same on every plane): the pass takes nrows rows of
    // each of nplanes planes from z, pass row r = plane r / nrows, row r % nrows
    const int64_t src_plane = int64_t(s) * p.src.Y * p.src.X * item;
    const int prows = nrows * nplanes;
    const int64_t cls_floats = int64_t((p.DX + classes - 1) / classes + UR - 1) / UR * UR * NOC * VB;  // class 0's
    const int64_t buf_row = classes * cls_floats;  // rowbuf floats per row
    const bool tap_pairs = kKwFusion && NOC == 1 && K == 3 && s == 2 && CBW == kFullCbw && !ncdhw;  // gather_tile_any
    for (int cls = 0; cls < classes; ++cls) {
      const int npos = (p.DX - cls + classes - 1) / classes;
      if (npos <= 0) continue;
      float* cls_buf = rowbuf + cls * cls_floats;
      int64_t src_off[27], w_off[27];
      int8_t span[27];  // tap_pairs: 2 at the first tap of a pair (gather_tile_pairs), else 1
      int group_begin[10] = {}, ngroups = 0, ntaps = 0;  // taps of row y grouped by kd, or (kd, kh): one_tile_rows
      auto close_group = [&] {
        if (ntaps > group_begin[ngroups]) group_begin[++ngroups] = ntaps;
      };
      for (int kd = 0; kd < K; ++kd) {
        const int sz = src_coord(p, z, kd);
        if (sz < 0 && !ncdhw) continue;
        for (int kh = 0; kh < K; ++kh) {
          const int sy = src_coord(p, y, kh);
          if (sy < 0 && !ncdhw) continue;
          const int kh_begin = ntaps;
          for (int kw = 0; kw < K; ++kw) {
            const int sx = src_coord(p, cls, kw);  // source x of the class's first position
            if (sx < 0 && !ncdhw) continue;
            src_off[ntaps] = ((int64_t(sz - p.src_z0) * p.src.Y + sy) * p.src.X + sx) * item;
            w_off[ntaps] = int64_t((kd * K + kh) * K + kw) * CBW * VB;
            span[ntaps] = 1;
            ++ntaps;
          }
          if (tap_pairs) pair_taps(src_off + kh_begin, w_off + kh_begin, span + kh_begin, ntaps - kh_begin, jstep);
          if (one_tile_rows(p)) close_group();
        }
        close_group();
      }
      // stride 1, K = 3: every kd group holds whole (kh) triples of kw taps; ordered by source offset
      // (backward-data's run backwards) they feed gather_tile_kw
      const bool kw_triples = kKwFusion && K == 3 && s == 1;
      if (kw_triples && p.transposed)
        for (int t = 0; t < ntaps; t += 3) std::swap(src_off[t], src_off[t + 2]), std::swap(w_off[t], w_off[t + 2]);
      if (ntaps == 0) {  // no tap reaches these rows (bwd_data, stride 2): the contribution is zero
        for (int r = 0; r < prows; ++r) std::fill(cls_buf + r * buf_row, cls_buf + r * buf_row + cls_floats, 0.f);
      }
      for (int sb = 0; sb < p.src.NB && ncdhw; ++sb)  // one_tile_rows: group g is (kd, kh) = (g / K, g % K)
        for (int g = 0; g < ngroups; ++g)
          for (int r = 0; r < prows; ++r) {
            const bool z0 = z + r / nrows == 0, y0 = y + r % nrows == 0;
            if ((z0 && g / K == 0) || (y0 && g % K == 0)) continue;
            const int t0 = group_begin[g], nt = group_begin[g + 1] - t0;
            const bool first = sb == 0 && g == int(z0) * K + int(y0);
            for (int x0 = 0; x0 < npos; x0 += UR)
              gather_tile<UR, NOC, kFullCbw, 2, true>(
                  src_n + sb * src_block + (r / nrows) * src_plane + (r % nrows) * src_row + x0 * jstep, w + sb * w_block,
                  w_ob, CBW, nt, src_off + t0, w_off + t0, jstep, first, cls_buf + r * buf_row + x0 * NOC * VB,
                  p.src_channel, x0 == 0);
          }
      for (int sb = 0; sb < p.src.NB && !ncdhw; ++sb)
        for (int g = 0; g < ngroups; ++g) {
          const int t0 = group_begin[g], nt = group_begin[g + 1] - t0;
          for (int r = 0; r < prows; ++r)
            for (int x0 = 0; x0 < npos; x0 += UR)
              gather_tile_any<UR, NOC>(src_n + sb * src_block + (r / nrows) * src_plane + (r % nrows) * src_row + x0 * jstep,
                                       w + sb * w_block, w_ob, CBW,
                                       nt, src_off + t0, w_off + t0, jstep, sb == 0 && g == 0,
                                       cls_buf + r * buf_row + x0 * NOC * VB, kw_triples,
                                       tap_pairs ? span + t0 : nullptr);
        }
    }
    for (int r = 0; r < prows; ++r)
      store_row<NOC>(p, n, ob0, z + r / nrows, y + (r % nrows) * ystep, rowbuf + r * buf_row, classes, cls_floats);
  }

  // The stride-2 forward on rows of one tile (at most kUr2 outputs): weight chunks of one (kd, kh) (the
  // kd chunk of the 4 x 4 short-row tile, 36 KiB, left no room in L1 for a second row), passes of
  // kTilesPerWeightPassS2 rows and, over whole planes, of kShortPassRows (session 13, 1 thread, CPU time:
  // 64 -> 64 16^3 N = 16 forward 11.8-12.3 -> 10.4-11.8 ms, 128 -> 128 16^3 2.28-2.52 -> 2.27-2.62).
  static bool one_tile_rows(const GatherPlanT<T>& p) { return p.stride == 2 && !p.transposed && p.DX <= kUr2; }

  // Destination rows per pass over the weights: enough for kTilesPerWeightPass tiles of UR positions
  // (kTilesPerWeightPassS2 per class for backward-data with stride 2) to reuse each (block, kd) weight
  // chunk from L1, as long as the chunk, the source rows and the rowbuf rows of a pass fit in 3/4 of the
  // L1 data cache (l1d_cache_bytes, tensor/cpu.h).
  static int rows_per_pass(const GatherPlanT<T>& p, int NOC, int UR) {
    const int classes = p.transposed ? p.stride : 1;  // gather_rows: tiles per class of x positions
    const int tiles = ((p.DX + classes - 1) / classes + UR - 1) / UR;
    // taps per kh that reach a class: counted for the short-row tiles only (docs/kernels.md, session 13)
    const int kh_taps = NOC == kGatherNocShort ? (p.K + classes - 1) / classes : p.K;
    const int64_t chunk = int64_t(NOC) * kh_taps * (one_tile_rows(p) ? 1 : kh_taps) * p.src.CBW * VB * sizeof(T);
    const int64_t src_row = int64_t(p.src.X) * p.src.CBW * sizeof(T);
    const int64_t buf_row = int64_t(classes) * tiles * UR * NOC * VB * 4;
    const int pass_tiles = classes > 1 || one_tile_rows(p) ? kTilesPerWeightPassS2 : kTilesPerWeightPass;
    const int step = p.transposed ? 1 : p.stride;  // source rows per row of the pass
    const int64_t budget = l1d_cache_bytes() * 3 / 4;
    const int pass_rows = p.transposed ? (p.DY + p.stride - 1) / p.stride : p.DY;  // rows of one parity
    int rows = std::min({kMaxRowsPerPass, pass_rows, (pass_tiles + tiles - 1) / tiles});
    while (rows > 1 && chunk + ((rows - 1) * step + p.K) * src_row + rows * buf_row > budget) --rows;
    return std::max(rows, 1);
  }

  // rowbuf, one row of (classes, cls_floats) (see gather_rows) -> the NCDHW row of its channels (+ bias,
  // or += when accumulating): position x at rowbuf + (x % classes) * cls_floats + (x / classes) * NOC * VB.
  // 8 positions x 8 channels at a time through an in-register transpose (transpose8.h), masked at the
  // row's end. Reads up to 7 positions past the row in rowbuf (inside the thread's buffer,
  // gather_row_floats); those lanes are never stored.
  template <int NOC>
  static void store_row(const GatherPlanT<T>& p, int n, int ob0, int z, int y, const float* rowbuf, int classes,
                        int64_t cls_floats) {
    const __m256i lane = _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7);
    const int npos = p.DX;
    for (int b = 0; b < NOC; ++b)
      for (int o0 = 0; o0 < VB; o0 += 8) {
        const int oc0 = (ob0 + b) * VB + o0;
        if (oc0 >= p.Oc) return;
        const int nch = std::min(8, p.Oc - oc0);
        float* d0 = p.dst + (((int64_t(n) * p.Oc + oc0) * p.DZ + z) * p.DY + y) * p.DX;
        const int64_t ch = int64_t(p.DZ) * p.DY * p.DX;  // channel stride of dst
        for (int i0 = 0; i0 < npos; i0 += 8) {
          __m256 r[8];
          for (int k = 0; k < 8; ++k) {
            const int i = i0 + k;
            r[k] = _mm256_loadu_ps(rowbuf + (i % classes) * cls_floats + (i / classes) * NOC * VB + b * VB + o0);
          }
          transpose8x8(r);  // r[c]: channel oc0 + c at positions i0 .. i0 + 7
          const int cnt = std::min(8, npos - i0);
          const __m256i mask = _mm256_cmpgt_epi32(_mm256_set1_epi32(cnt), lane);
          for (int c = 0; c < nch; ++c) {
            float* d = d0 + c * ch + i0;
            __m256 v = r[c];
            if (p.accumulate)
              v = _mm256_add_ps(v, cnt == 8 ? _mm256_loadu_ps(d) : _mm256_maskload_ps(d, mask));
            else if (p.bias)
              v = _mm256_add_ps(v, _mm256_set1_ps(p.bias[oc0 + c]));
            if (cnt == 8)
              _mm256_storeu_ps(d, v);
            else
              _mm256_maskstore_ps(d, mask, v);
          }
        }
      }
  }

  // Short rows (at most kShortRow positions, the 4^3 latent grids), where most of an 8-position tile
  // would be discarded: tiles of kShortRow positions x 4, 2 or 1 blocks over the nob blocks from ob0.
  static void gather_short_rows(const GatherPlanT<T>& p, int n, int ob0, int nob, int z, int y, int nr, int ystep,
                                float* rowbuf, int nplanes) {
    int b = 0;
    for (; nob - b >= 4; b += 4) gather_rows<kShortRow, 4>(p, n, ob0 + b, z, y, nr, ystep, rowbuf, nplanes);
    if (nob - b >= 2) {
      gather_rows<kShortRow, 2>(p, n, ob0 + b, z, y, nr, ystep, rowbuf, nplanes);
      b += 2;
    }
    if (nob - b == 1) gather_rows<kShortRow, 1>(p, n, ob0 + b, z, y, nr, ystep, rowbuf, nplanes);
  }

  // pack_src: the source planes destination planes [z, z_end) of item n read into own.src.data, own.src_z0
  // the first of them
  static void pack_window(const GatherPlanT<T>& p, int n, int z, int z_end, GatherPlanT<T>& own) {
    int lo = std::numeric_limits<int>::max(), hi = -1;  // over the taps reaching the first and last plane
    for (int k = 0; k < p.K; ++k) {
      const int a = src_coord(p, z, k), b = src_coord(p, z_end - 1, k);
      if (a >= 0) lo = std::min(lo, a);
      if (b >= 0) hi = std::max(hi, b);
    }
    own.src_n0 = n, own.src_z0 = lo;
    if (hi >= lo) p.pack_src(p.pack_src_ctx, n, lo, hi - lo + 1, p.src.Z, own.src.data);
  }

  // Parallel over (n, z or kShortPassRows chunk) slabs, each thread its thread_share of them (the split the
  // packs use, so it reads the source lines it packed), every group of NOC output blocks in turn; each
  // task owns its rows.
  // The tile: kUr2 positions x 2 blocks, groups short of 2 blocks block by block with kUr1 positions
  // (kUr1 / 2 on rows that short: at 32 -> 8 8^3 the full tile left half its positions idle, 2x faster);
  // on short rows on AVX-512, kShortRow positions x up to 4 blocks (4 x 4: the same 16 accumulators;
  // AVX2's 16 registers do not hold it), gather_short_rows. Backward-data with stride 2 takes the rows
  // of each parity in passes of `rows` (ystep = 2, gather_rows); its tiles go by the positions per class
  // (at 8 gx positions a row the 8 x 2 tile left half idle: docs/kernels.md, session 13).
  static void gather(const GatherPlanT<T>& p) {
    const int classes = p.transposed ? p.stride : 1;  // gather_rows: x positions of a class share their taps
    const int class_pos = (p.DX + classes - 1) / classes;
    const bool short_rows = VB == 16 && class_pos <= kShortRow;
    const int NOC = short_rows ? kGatherNocShort : kGatherNoc;
    const int rows = rows_per_pass(p, NOC, short_rows ? kShortRow : kUr2);
    const int groups = (p.OB + NOC - 1) / NOC;
    const int planes = one_tile_rows(p) && rows == p.DY ? std::clamp(kShortPassRows / p.DY, 1, p.DZ) : 1;
    const int zchunks = (p.DZ + planes - 1) / planes;
    const int64_t slabs = int64_t(p.src.N) * zchunks;
    // Where the packed weights outweigh the packed source (few positions, many channels: the 4^3 latent at
    // batch 1, 7 MiB of fp32 weights for 64 outputs), the tasks are (group, slab) in group order instead:
    // each thread reads only its groups' weights, the half pack_weights' (ob-major) split packed on it
    // (shared packs only: not with a per-thread copy of the weights or window of the source).
    const int64_t weight_items = int64_t(p.OB) * p.src.NB * p.K * p.K * p.K * p.src.CBW * VB;
    const bool by_group = !p.pack_w && !p.pack_src && groups >= omp_get_max_threads() && weight_items > int64_t(p.src.N) * p.src.batch();
    const profiler::Region region("conv3d.gather");  // a span per thread (profiler.h)
#pragma omp parallel firstprivate(region)
    {
      const auto [begin, end] = thread_share(by_group ? groups * slabs : slabs, omp_get_thread_num(), omp_get_num_threads());
      float* rowbuf = p.rowbuf + omp_get_thread_num() * p.rowbuf_floats;
      // own.w, own.src: this thread's copy of the weights and window of the source when it packs them
      // (pack_w, pack_src), in its thread_scratch: the weights, then the window
      GatherPlanT<T> own = p;
      const int64_t w_items = p.pack_w ? (p.w_floats + 15) / 16 * 16 : 0;
      const int64_t src_items = p.pack_src ? p.src.batch() + kSlackItems : 0;
      T* scratch = w_items + src_items > 0
                       ? reinterpret_cast<T*>(thread_scratch(int64_t((w_items + src_items) * sizeof(T) / sizeof(float))))
                       : nullptr;
      if (p.pack_w) {
        p.pack_w(p.pack_ctx, scratch);
        own.w = scratch;
      }
      if (p.pack_src) own.src.data = scratch + w_items;
      int window_begin = 0, window_end = 0;  // pack_src: the window's destination planes, of item own.src_n0
      auto task = [&](int g, int64_t slab) {
        const int n = int(slab / zchunks), zc = int(slab % zchunks);
        const int z = zc * planes, nplanes = std::min(planes, p.DZ - z);
        if (p.pack_src && (n != own.src_n0 || z < window_begin || z >= window_end)) {  // planes = 1, not by_group
          window_begin = z, window_end = std::min({z + p.src_window, p.DZ, z + int(end - slab)});
          pack_window(p, n, z, window_end, own);
        }
        const int ob0 = g * NOC, nob = p.OB - ob0 < NOC ? p.OB - ob0 : NOC;
        const int ystep = p.transposed ? p.stride : 1;
        for (int y_block = 0; y_block < p.DY; y_block += rows * ystep)
          for (int y = y_block; y < std::min(p.DY, y_block + ystep); ++y) {  // one pass per row parity
            const int nr = std::min(rows, (p.DY - y + ystep - 1) / ystep);
            if (short_rows) {
              if constexpr (VB == 16) gather_short_rows(own, n, ob0, nob, z, y, nr, ystep, rowbuf, nplanes);
            } else if (nob < NOC && class_pos <= kUr1 / 2) {  // rows of 5 .. 8 positions (AVX-512): half-width tiles
              for (int b = 0; b < nob; ++b) gather_rows<kUr1 / 2, 1>(own, n, ob0 + b, z, y, nr, ystep, rowbuf, nplanes);
            } else if (nob < NOC) {
              for (int b = 0; b < nob; ++b) gather_rows<kUr1, 1>(own, n, ob0 + b, z, y, nr, ystep, rowbuf, nplanes);
            } else {
              gather_rows<kUr2, kGatherNoc>(own, n, ob0, z, y, nr, ystep, rowbuf, nplanes);
            }
          }
      };
      if (by_group)
        for (int64_t t = begin; t < end; ++t) task(int(t / slabs), t % slabs);
      else
        for (int g = 0; g < groups; ++g)
          for (int64_t slab = begin; slab < end; ++slab) task(g, slab);
    }
  }
};

}  // namespace genudc::conv3d_detail
