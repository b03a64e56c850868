// conv3d backward-weights SIMD driver (the blocked one: wgrad_blocked and the bf16 driver in the
// dispatchers), over the xsimd Arch and the item type T as the gather of conv3d_simd.h, whose TileOps
// give its multiply-add; instantiated in conv3d_avx512.cpp, conv3d_avx2.cpp and conv3d_avx512bf16.cpp.
#pragma once
#include "conv3d_simd.h"

namespace genudc::conv3d_detail {

template <class Arch, class T = float>
struct Conv3dWgradSimd {
  using B = xsimd::batch<float, Arch>;
  using Ops = TileOps<Arch, T>;
  using V = typename Ops::V;
  static constexpr int VB = int(B::size);
  static constexpr bool kKwFusion = Conv3dSimd<Arch, T>::kKwFusion;  // wgrad_tile_kw
  // Output rows per backward-weights tile: at least kWgradRows, and on short rows enough for about
  // kWgradItems gy items (at most kWgradMaxRows), so that the accumulator loads and stores of a tile
  // are amortised over as many multiply-adds as on a 16-wide row. bf16 rows hold half the gy items,
  // so twice the rows (measured A/B, 1 thread: 128->128 16^3 N=4 -12 %).
  static constexpr int kWgradRows = 4 * Ops::kPositionsPerGyItem;
  static constexpr int kWgradItems = 64, kWgradMaxRows = 16;
  static int wgrad_rows(int gy_items_per_row) {
    return std::clamp((kWgradItems + gy_items_per_row - 1) / gy_items_per_row, kWgradRows, kWgradMaxRows);
  }

  // Backward-weights tile: part[i][b] (VB outputs) += sum over `rows` output rows and gy items ow of
  // x[x_row[r] + ow * xstep + i] * gy[b][r * gy_row + ow]. part rows are `pstride` floats apart (one
  // row per input channel). Several output rows per call amortise the accumulator loads and stores.
  template <int ICT, int NOC>
  static void wgrad_tile(const T* xs, int64_t xstep, const int64_t* x_row, const T* gys, int64_t gy_ob,
                         int64_t gy_row, int rows, int OW, float* part, int64_t pstride) {
    B acc[ICT][NOC];
    for (int i = 0; i < ICT; ++i)
      for (int b = 0; b < NOC; ++b) acc[i][b] = B::load_aligned(part + i * pstride + b * VB);
    for (int r = 0; r < rows; ++r) {
      const T* xr = xs + x_row[r];
      const T* gr = gys + r * gy_row;
      for (int ow = 0; ow < OW; ++ow) {
        V g_oc[NOC];
        for (int b = 0; b < NOC; ++b) g_oc[b] = Ops::load(gr + b * gy_ob + ow * VB);
        for (int i = 0; i < ICT; ++i) {
          const V x_bcast = Ops::bcast(xr + ow * xstep + i);
          for (int b = 0; b < NOC; ++b) acc[i][b] = Ops::madd(x_bcast, g_oc[b], acc[i][b]);
        }
      }
    }
    for (int i = 0; i < ICT; ++i)
      for (int b = 0; b < NOC; ++b) acc[i][b].store_aligned(part + i * pstride + b * VB);
  }

  // wgrad_tile for the three kw taps of one (kd, kh) at stride 1, fused: x position q of a row feeds
  // the taps kw = s through gy[q - s], so each broadcast of x serves 3 * NOC multiply-adds (3 gy vectors
  // per block kept in registers, sliding along the row). part[s] of tap kw = s is `tstride` floats after
  // part[0]. Needs OW >= 2 (the head and tail steps below).
  template <int ICT, int NOC>
  static void wgrad_tile_kw(const T* xs, int64_t xstep, const int64_t* x_row, const T* gys, int64_t gy_ob,
                            int64_t gy_row, int rows, int OW, float* part, int64_t pstride, int64_t tstride) {
    B acc[3][ICT][NOC];
    for (int sh = 0; sh < 3; ++sh)
      for (int i = 0; i < ICT; ++i)
        for (int b = 0; b < NOC; ++b) acc[sh][i][b] = B::load_aligned(part + sh * tstride + i * pstride + b * VB);
    for (int r = 0; r < rows; ++r) {
      const T* xr = xs + x_row[r];
      const T* gr = gys + r * gy_row;
      V g[3][NOC];  // g[s]: gy at position q - s
      // x position q against the taps s in [LO, HI] (those with 0 <= q - s < OW)
      auto step = [&](int q, auto lo, auto hi, bool load) {
        for (int sh = 2; sh > 0; --sh)
          for (int b = 0; b < NOC; ++b) g[sh][b] = g[sh - 1][b];
        if (load)
          for (int b = 0; b < NOC; ++b) g[0][b] = Ops::load(gr + b * gy_ob + q * VB);
        for (int i = 0; i < ICT; ++i) {
          const V x_bcast = Ops::bcast(xr + q * xstep + i);
          for (int sh = decltype(lo)::value; sh <= decltype(hi)::value; ++sh)
            for (int b = 0; b < NOC; ++b) acc[sh][i][b] = Ops::madd(x_bcast, g[sh][b], acc[sh][i][b]);
        }
      };
      for_each_kw_window(OW, step);
    }
    for (int sh = 0; sh < 3; ++sh)
      for (int i = 0; i < ICT; ++i)
        for (int b = 0; b < NOC; ++b) acc[sh][i][b].store_aligned(part + sh * tstride + i * pstride + b * VB);
  }

  // wgrad_tile on an NCDHW x (x_channels > 0): input channel i of the tile at xs + i * cs, output row r's
  // gy at gys + gy_off[r], and only the positions ow0 <= ow < ow1 whose x cell is inside the grid (the
  // packed grid's margin cells add 0 * gy, which leaves every sum as it is: the same bits for finite gy).
  // x of position ow at xs + x_row[r] + (ow - ow0) * xstep.
  template <int ICT, int NOC>
  static void wgrad_tile_nc(const T* xs, int64_t cs, int64_t xstep, const int64_t* x_row, const T* gys,
                            const int64_t* gy_off, int64_t gy_ob, int rows, int ow0, int ow1, float* part,
                            int64_t pstride) {
    B acc[ICT][NOC];
    for (int i = 0; i < ICT; ++i)
      for (int b = 0; b < NOC; ++b) acc[i][b] = B::load_aligned(part + i * pstride + b * VB);
    for (int r = 0; r < rows; ++r) {
      const T* xc[ICT];
      for (int i = 0; i < ICT; ++i) xc[i] = xs + x_row[r] + i * cs;
      const T* gr = gys + gy_off[r];
      for (int ow = ow0; ow < ow1; ++ow) {
        V g_oc[NOC];
        for (int b = 0; b < NOC; ++b) g_oc[b] = Ops::load(gr + b * gy_ob + ow * VB);
        for (int i = 0; i < ICT; ++i) {
          const V x_bcast = Ops::bcast(xc[i] + (ow - ow0) * xstep);
          for (int b = 0; b < NOC; ++b) acc[i][b] = Ops::madd(x_bcast, g_oc[b], acc[i][b]);
        }
      }
    }
    for (int i = 0; i < ICT; ++i)
      for (int b = 0; b < NOC; ++b) acc[i][b].store_aligned(part + i * pstride + b * VB);
  }

  struct WgradRows {  // the operands of one wgrad_channels call
    const T* xs;
    int64_t xstep;
    const int64_t* x_row;  // per output row: its x row's offset from xs
    const T* gys;
    int64_t gy_ob, gy_row;
    int rows, OW;
  };

  // wgrad_tile over cnt input channels, 8 at a time; KW: wgrad_tile_kw (one output block, 24
  // accumulators; the taps kw = 0, 1, 2 of part `tstride` floats apart).
  template <int NOC, bool KW = false>
  static void wgrad_channels(int cnt, const WgradRows& a, float* part, int64_t pstride, int64_t tstride = 0) {
    for (int ic0 = 0; ic0 < cnt; ic0 += 8) {
      const T* x = a.xs + ic0;
      float* pt = part + ic0 * pstride;
      auto tile = [&](auto ict) {
        constexpr int ICT = decltype(ict)::value;
        if constexpr (KW)
          wgrad_tile_kw<ICT, NOC>(x, a.xstep, a.x_row, a.gys, a.gy_ob, a.gy_row, a.rows, a.OW, pt, pstride, tstride);
        else
          wgrad_tile<ICT, NOC>(x, a.xstep, a.x_row, a.gys, a.gy_ob, a.gy_row, a.rows, a.OW, pt, pstride);
      };
      switch (cnt - ic0 < 8 ? cnt - ic0 : 8) {
        case 1: tile(std::integral_constant<int, 1>{}); break;
        case 2: tile(std::integral_constant<int, 2>{}); break;
        case 3: tile(std::integral_constant<int, 3>{}); break;
        case 4: tile(std::integral_constant<int, 4>{}); break;
        case 5: tile(std::integral_constant<int, 5>{}); break;
        case 6: tile(std::integral_constant<int, 6>{}); break;
        case 7: tile(std::integral_constant<int, 7>{}); break;
        default: tile(std::integral_constant<int, 8>{}); break;
      }
    }
  }

  // One task of wgrad on an NCDHW x (p.x_channels > 0, fp32): the rows [r_begin, r_end) of input block
  // ib against output blocks ob0 .. ob0 + nob - 1, in wgrad's order (row tiles, then taps, then 8 input
  // channels at a time), each tap over the rows and positions whose x cell is inside the grid, read
  // straight from x: no packed copy (at stride 2 the pack was 12 % of backward-weights at 64 -> 64 16^3
  // N = 16, docs/kernels.md "Session 14: stride 2 on batched small grids").
  static void wgrad_ncdhw_x(const WgradPlanT<T>& p, int ib, int ob0, int nob, int64_t r_begin, int64_t r_end,
                            float* part) {
    const int K = p.K, CBW = p.x.CBW, s = p.stride, P = p.pad;
    const int D = p.x.Z, H = p.x.Y, W = p.x.X, OD = p.gy.Z, OH = p.gy.Y, OW = p.gy.X;
    const int cnt = std::min(CBW, p.x_channels - ib * CBW);
    const int64_t cs = int64_t(D) * H * W, pstride = int64_t(nob) * VB, plane_rows = int64_t(OD) * OH;
    const int tile_rows = wgrad_rows(OW);
    int ow0[3], ow1[3];  // per kw: the positions ow with 0 <= ow * s - P + kw < W
    for (int kw = 0; kw < K; ++kw) {
      ow0[kw] = std::max(0, (P - kw + s - 1) / s);
      ow1[kw] = W - 1 + P - kw < 0 ? 0 : std::min(OW, (W - 1 + P - kw) / s + 1);
    }
    for (int64_t r = r_begin; r < r_end;) {
      const int64_t r_n = r % plane_rows;
      const int rows = int(std::min<int64_t>({tile_rows, plane_rows - r_n, r_end - r}));
      const int n = int(r / plane_rows);
      const T* gys = p.gy.data + n * p.gy.batch() + ob0 * p.gy.block() + r_n * OW * VB;
      const T* x_nb = p.x.data + (int64_t(n) * p.x_channels + ib * CBW) * cs;
      for (int kd = 0; kd < K; ++kd)
        for (int kh = 0; kh < K; ++kh) {
          int64_t x_row[kWgradMaxRows], gy_off[kWgradMaxRows];
          int m = 0;  // the tile's rows whose x row (kd, kh) is inside the grid
          for (int i = 0; i < rows; ++i) {
            const int iz = int((r_n + i) / OH) * s - P + kd, iy = int((r_n + i) % OH) * s - P + kh;
            if (iz < 0 || iz >= D || iy < 0 || iy >= H) continue;
            x_row[m] = (int64_t(iz) * H + iy) * W, gy_off[m] = int64_t(i) * OW * VB, ++m;
          }
          for (int kw = 0; kw < K && m > 0; ++kw) {
            if (ow0[kw] >= ow1[kw]) continue;
            const T* xs = x_nb + int64_t(ow0[kw]) * s - P + kw;
            float* pt = part + int64_t((kd * K + kh) * K + kw) * CBW * pstride;
            for (int ic0 = 0; ic0 < cnt; ic0 += 8) {
              auto tile = [&](auto ict, auto noc) {
                wgrad_tile_nc<decltype(ict)::value, decltype(noc)::value>(xs + ic0 * cs, cs, s, x_row, gys, gy_off,
                                                                         p.gy.block(), m, ow0[kw], ow1[kw],
                                                                         pt + ic0 * pstride, pstride);
              };
              auto channels = [&](auto noc) {
                switch (cnt - ic0 < 8 ? cnt - ic0 : 8) {
                  case 1: tile(std::integral_constant<int, 1>{}, noc); break;
                  case 2: tile(std::integral_constant<int, 2>{}, noc); break;
                  case 3: tile(std::integral_constant<int, 3>{}, noc); break;
                  case 4: tile(std::integral_constant<int, 4>{}, noc); break;
                  case 5: tile(std::integral_constant<int, 5>{}, noc); break;
                  case 6: tile(std::integral_constant<int, 6>{}, noc); break;
                  case 7: tile(std::integral_constant<int, 7>{}, noc); break;
                  default: tile(std::integral_constant<int, 8>{}, noc); break;
                }
              };
              if (nob == kWgradNoc)
                channels(std::integral_constant<int, kWgradNoc>{});
              else
                channels(std::integral_constant<int, 1>{});
            }
          }
        }
      r += rows;
    }
  }

  // Parallel over (group of NOC output blocks, input block, row chunk); each task owns its part (with
  // p.store_part, its thread's scratch, stored to gw as the task ends: wgrad_with_parts).
  // schedule(static): thread t's tasks are the t-th contiguous share of (group, input block), the
  // share wgrad_with_parts' sum (static over (group, input block, channel)) gives thread t, so each
  // thread sums the parts it wrote (with schedule(dynamic) half of them came from the other thread's
  // cache: across the L3s in the far state).
  static void wgrad(const WgradPlanT<T>& p) {
    constexpr int NOC = kWgradNoc;
    const int K = p.K, KK = K * K * K, CBW = p.x.CBW, OB = p.gy.NB;
    const int OD = p.gy.Z, OH = p.gy.Y, OW = p.gy.X;
    const int groups = (OB + NOC - 1) / NOC;
    const int64_t rows = int64_t(p.gy.N) * OD * OH, part_task = int64_t(KK) * CBW * NOC * VB;
    const int64_t tasks = int64_t(groups) * p.x.NB * p.chunks;
    const profiler::Region region("conv3d.wgrad");  // a span per thread (profiler.h)
#pragma omp parallel for schedule(static) firstprivate(region)
    for (int64_t t = 0; t < tasks; ++t) {
      const int chunk = int(t % p.chunks), ib = int((t / p.chunks) % p.x.NB), g = int(t / (int64_t(p.chunks) * p.x.NB));
      const int ob0 = g * NOC, nob = OB - ob0 < NOC ? OB - ob0 : NOC;
      const int64_t pstride = int64_t(nob) * VB;
      float* part = p.store_part ? thread_scratch(part_task) : p.part + t * part_task;
      std::fill(part, part + part_task, 0.f);  // each task zeroes its own partial sums (in parallel, into cache)
      const int64_t r_begin = rows * chunk / p.chunks, r_end = rows * (chunk + 1) / p.chunks;
      if constexpr (std::is_same_v<T, float>) {
        if (p.x_channels > 0) {
          wgrad_ncdhw_x(p, ib, ob0, nob, r_begin, r_end, part);
          if (p.store_part) p.store_part(p.store_ctx, g, ib, part);
          continue;
        }
      }
      const int64_t plane_rows = int64_t(OD) * OH;  // output rows per batch item
      const int tile_rows = wgrad_rows(OW);
      // The tile of rows from r: batch item n, `rows` rows of it (gy rows of one n are contiguous),
      // x_row[i] the x row of output row (od, oh) at tap 0 (margin = pad cancels -pad).
      auto tile_at = [&](int64_t r, int& n, int64_t* x_row) {
        const int64_t r_n = r % plane_rows;
        const int rows = int(std::min<int64_t>({tile_rows, plane_rows - r_n, r_end - r}));
        for (int i = 0; i < rows; ++i) x_row[i] = ((r_n + i) / OH * p.x.Y + (r_n + i) % OH) * p.stride * p.x.X * CBW;
        n = int(r / plane_rows);
        return rows;
      };
      // Large stride-2 grids: the next tile's x rows to L2 while this one runs the tap (wgrad_prefetches_x)
      const int64_t x_row_bytes = ((int64_t(OW) * Ops::kPositionsPerGyItem - 1) * p.stride + K) * CBW * int64_t(sizeof(T));
      for (int64_t r = r_begin; r < r_end;) {
        int n, next_n = 0;
        int64_t x_row[kWgradMaxRows], next_row[kWgradMaxRows];
        const int rows = tile_at(r, n, x_row);
        const int next_rows = wgrad_prefetches_x(p) && r + rows < r_end ? tile_at(r + rows, next_n, next_row) : 0;
        const T* gys = p.gy.data + n * p.gy.batch() + ob0 * p.gy.block() + r % plane_rows * OW * VB;
        const T* x_nb = p.x.data + n * p.x.batch() + ib * p.x.block();
        const T* next_nb = p.x.data + next_n * p.x.batch() + ib * p.x.block();
        const bool kw_fused = kKwFusion && K == 3 && p.stride == 1 && OW >= 2;
        for (int kd = 0; kd < K; ++kd)
          for (int kh = 0; kh < K; ++kh)
            for (int kw = 0; kw < K; ++kw) {
              for (int i = kw; i < next_rows; i += K) {  // (kd, kh)'s rows of the next tile, a third at each kw
                const char* row = reinterpret_cast<const char*>(next_nb + (int64_t(kd) * p.x.Y + kh) * p.x.X * CBW + next_row[i]);
                for (int64_t b = 0; b < x_row_bytes; b += 64) _mm_prefetch(row + b, _MM_HINT_T1);
              }
              const int tap = (kd * K + kh) * K + kw;
              const WgradRows a{x_nb + ((int64_t(kd) * p.x.Y + kh) * p.x.X + kw) * CBW,
                                int64_t(p.stride) * CBW * Ops::kPositionsPerGyItem, x_row, gys, p.gy.block(),
                                int64_t(OW) * VB, rows, OW};
              float* pt = part + int64_t(tap) * CBW * pstride;
              if (kw_fused && nob == 1) {  // the three kw taps at once
                wgrad_channels<1, true>(CBW, a, pt, pstride, int64_t(CBW) * pstride);
                break;
              }
              if (nob == NOC)
                wgrad_channels<NOC>(CBW, a, pt, pstride);
              else
                wgrad_channels<1>(CBW, a, pt, pstride);
            }
        r += rows;
      }
      if (p.store_part) p.store_part(p.store_ctx, g, ib, part);
    }
  }
};

}  // namespace genudc::conv3d_detail
