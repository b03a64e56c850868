// Winograd F(2x2x2, 3x3x3) backward-weights, the AVX-512 driver (winograd_wgrad.h) over the item type
// of its GEMM operands, instantiated in winograd_wgrad_avx512.cpp (fp32) and
// winograd_wgrad_avx512bf16.cpp (bf16 pairs, built with -mavx512bf16). The tile transforms of x (B^T
// per axis) and gy (A per axis) run in fp32, 16 tiles of one channel per vector straight from NCDHW,
// and store through Ops (x through a per-position transpose to 16 channels per item row); then the 64
// per-position GEMMs dW~[p] += dY~[p]^T X~[p] over each block of tiles.
//
// Ops (the item type and its operations):
//   Item, V            an operand item (float, or a uint32_t bf16 pair) and a vector of 16 of them
//   kTiles             tiles per item along the GEMM's K (1, or 2: a pair (tile 2k, tile 2k + 1))
//   put_tiles(dst, v)  stores 16 consecutive tiles v of one channel as 16 / kTiles items at dst
//   kStageQ, slot(j)   a stage of 16 channels' put_tiles for one position: kStageQ items, channel j's
//                      at slot(j) (64-byte aligned rows)
//   transpose_rows(s, d, ld)  the stage s as 16 / kTiles rows of 16 channels' items, ld items apart at d
//   load(p), bcast(p)  16 items from p, item *p in every lane
//   madd(g, x, acc)    acc += sum over the item's tiles of g * x (16 fp32 lanes)
#pragma once
#include <immintrin.h>
#include <omp.h>

#include <algorithm>

#include "winograd_transform.h"
#include "winograd_wgrad.h"

namespace genudc::conv3d_detail {

template <class Ops>
struct WinoWgradSimd {
  using Item = typename Ops::Item;
  using V = typename Ops::V;

  // A dy, A = (A^T)^T with A^T rows (1, 1, 1, 0), (0, 1, -1, -1): (dy0, dy0 + dy1, dy0 - dy1, -dy1).
  static void output_grad_transform(__m512 e0, __m512 e1, __m512* o) {
    o[0] = e0, o[1] = _mm512_add_ps(e0, e1), o[2] = _mm512_sub_ps(e0, e1);
    o[3] = _mm512_sub_ps(_mm512_setzero_ps(), e1);
  }

  // A run of a block's tiles within one row of tiles, inside one group of 16 (lanes i0 .. i0 + 15): its
  // 2 x 2 rows of gy cells fill lanes j0 .. of the group's 32 floats (2 cells a tile) per row.
  struct GyRun {
    int64_t off;      // channel 0's cell (2td, 2th, 2tw - j0) of the first tile, from gy's batch item 0
    uint32_t lanes;   // of the 32: j0 .. j0 + cells - 1 (cells: 2 a tile, the last 1 at an odd W's end)
    int i0, na, nb;   // the group's first tile; gy rows along d and h inside the grid (2, or 1)
  };
  static constexpr int kMaxRuns = 256;  // one a tile at most, T <= 256

  // The runs of the block's tiles t0 .. t0 + tb - 1, group by group (divisions once a run, not once a
  // run and channel: per channel they had made the gy transform 2x the blocked one at 64 -> 64 16^3).
  static int gy_runs(const WinoWgradPlan& p, int64_t t0, int tb, GyRun* runs) {
    int count = 0;
    for (int i = 0; i < tb;) {
      const int64_t t = t0 + i;
      const int tw = int(t % p.TW), th = int(t / p.TW % p.TH), td = int(t / p.TW / p.TH % p.TD);
      const int64_t n = t / (int64_t(p.TW) * p.TH * p.TD);
      const int i0 = i / 16 * 16, run = std::min({i0 + 16 - i, tb - i, p.TW - tw});
      const int cells = std::min(2 * run, p.W - 2 * tw), j0 = 2 * (i - i0);
      const int64_t cell = ((n * p.Cout * p.D + 2 * td) * p.H + 2 * th) * p.W + 2 * tw;
      runs[count++] = {cell - j0, uint32_t((uint64_t(1) << cells) - 1) << j0, i0, std::min(2, p.D - 2 * td),
                       std::min(2, p.H - 2 * th)};
      i += run;
    }
    return count;
  }

  // dY~[q][o][0 .. tb) (fp32 tiles, or bf16 pairs of them) of output channel o, 16 tiles per vector,
  // straight from gy (N, Cout, D, H, W): each of a group's 2 x 2 rows of gy cells holds its 16 tiles'
  // even and odd cells in 32 floats (one run at TW >= 16, two at TW = 8), split by a permute each, then
  // (A (x) A (x) A); cells past the grid and lanes past tile tb - 1 zero. gt: (64, OB * 16, ldk).
  static void gy_channel(const WinoWgradPlan& p, const GyRun* runs, int nruns, int o, Item* gt) {
    const __m512i even = _mm512_set_epi32(30, 28, 26, 24, 22, 20, 18, 16, 14, 12, 10, 8, 6, 4, 2, 0);
    const __m512i odd = _mm512_add_epi32(even, _mm512_set1_epi32(1));
    const int64_t sz = int64_t(p.H) * p.W;
    const float* src = p.gy + o * p.D * sz;
    const int64_t next_channel = p.D * sz;  // floats
    for (int r = 0; r < nruns;) {
      const int i0 = runs[r].i0;
      __m512 lo[2][2], hi[2][2];  // [a][b]: lanes 2j, 2j + 1 of (lo, hi) = cells 2tw, 2tw + 1 of tile i0 + j
      for (int a = 0; a < 2; ++a)
        for (int b = 0; b < 2; ++b) lo[a][b] = hi[a][b] = _mm512_setzero_ps();
      for (; r < nruns && runs[r].i0 == i0; ++r) {
        const GyRun& run = runs[r];
        for (int a = 0; a < 2; ++a)  // fixed bounds, the rows past the grid masked off: lo, hi stay in registers
          for (int b = 0; b < 2; ++b) {
            const uint32_t lanes = a < run.na && b < run.nb ? run.lanes : 0;
            // lane j reads cell 2tw + j - j0: masked loads from j0 floats before the run's first cell (the
            // lanes before j0 read nothing; expand loads, which need no offset, measured within noise of these)
            const uintptr_t at = reinterpret_cast<uintptr_t>(src) + 4 * uint64_t(run.off + a * sz + b * p.W);
            lo[a][b] = _mm512_mask_loadu_ps(lo[a][b], __mmask16(lanes), reinterpret_cast<const float*>(at));
            hi[a][b] = _mm512_mask_loadu_ps(hi[a][b], __mmask16(lanes >> 16), reinterpret_cast<const float*>(at + 64));
            // the next channel's cells: runs of up to 128 bytes, H * W apart, which the hardware prefetcher
            // missed (without, one of these loads took 16 % of the bf16 kernel's samples at 32 -> 32 64^3;
            // first and last line only measured the same)
            const char* next = reinterpret_cast<const char*>(at + 4 * (next_channel + __builtin_ctz(run.lanes)));
            _mm_prefetch(next, _MM_HINT_T0), _mm_prefetch(next + 64, _MM_HINT_T0), _mm_prefetch(next + 124, _MM_HINT_T0);
          }
      }
      __m512 u[2][2][4];
      for (int a = 0; a < 2; ++a)
        for (int b = 0; b < 2; ++b)
          output_grad_transform(_mm512_permutex2var_ps(lo[a][b], even, hi[a][b]),
                                _mm512_permutex2var_ps(lo[a][b], odd, hi[a][b]), u[a][b]);
      Item* dst = gt + int64_t(o) * p.ldk + i0 / Ops::kTiles;
      for (int c = 0; c < 4; ++c) {
        __m512 w[2][4], v[4];
        for (int a = 0; a < 2; ++a) output_grad_transform(u[a][0][c], u[a][1][c], w[a]);
        for (int b = 0; b < 4; ++b) {
          output_grad_transform(w[0][b], w[1][b], v);
          for (int a = 0; a < 4; ++a) Ops::put_tiles(dst + ((a * 4 + b) * 4 + c) * p.gq, v[a]);
        }
      }
    }
  }

  // A run of a block's tiles within one row of tiles, inside one group of 16 (lanes j0 .. j0 + run - 1
  // of the group's tiles i0 ..), for x: rows z0 + a, y0 + b (a, b < 4) of its tiles' 4^3 cells, which
  // start at cell (2td - 1, 2th - 1, 2tw - 1); cells outside the grid are the zero padding.
  struct XRun {
    int n, z0, y0;       // batch item; the first cell rows along d and h (2td - 1, 2th - 1)
    int a0, a1, b0, b1;  // the rows inside the grid: a0 <= a < a1, b0 <= b < b1
    int i0;              // the group's first tile
    int64_t w0;          // the cell lane 0 reads along w: up = 1 of the 32 (2tw - 1 - 2j0), up = 2 of the 16
                         // source cells (tw - j0), tw the run's first tile
    // lanes read: up = 1 of the 32, cells (2tw - 1, 2tw) from w0 (lm), (2tw + 1, 2tw + 2) from w0 + 2 (lp);
    // up = 2 of the 16, source cells tw - 1 (lm), tw + 1 (lp), tw (l1)
    uint32_t lm, lp, l1;
  };

  // The x runs of the block's tiles t0 .. t0 + tb - 1, group by group.
  static int x_runs(const WinoWgradPlan& p, int64_t t0, int tb, XRun* runs) {
    int count = 0;
    for (int i = 0; i < tb;) {
      const int64_t t = t0 + i;
      const int tw = int(t % p.TW), th = int(t / p.TW % p.TH), td = int(t / p.TW / p.TH % p.TD);
      const int i0 = i / 16 * 16, j0 = i - i0, run = std::min({i0 + 16 - i, tb - i, p.TW - tw});
      XRun& r = runs[count++];
      r.n = int(t / (int64_t(p.TW) * p.TH * p.TD)), r.z0 = 2 * td - 1, r.y0 = 2 * th - 1, r.i0 = i0;
      r.a0 = td == 0, r.a1 = std::min(4, p.D - r.z0), r.b0 = th == 0, r.b1 = std::min(4, p.H - r.y0);
      const uint32_t tiles = uint32_t((uint64_t(1) << run) - 1) << j0;
      if (p.up == 1) {
        r.w0 = 2 * tw - 1 - 2 * j0;
        r.lm = uint32_t(((uint64_t(1) << 2 * run) - 1) << 2 * j0) & ~(tw == 0 ? 1u << 2 * j0 : 0u);
        const int inside = std::min(2 * run, p.W - 2 * tw - 1);  // of the cells 2tw + 1 ..
        r.lp = uint32_t(((uint64_t(1) << inside) - 1) << 2 * j0), r.l1 = 0;
      } else {
        r.w0 = tw - j0, r.l1 = tiles;
        r.lm = tiles & ~(tw == 0 ? 1u << j0 : 0u);
        r.lp = tiles & ~(tw + run == p.TW ? 1u << (j0 + run - 1) : 0u);
      }
      i += run;
    }
    return count;
  }

  // X~[q][c][0 .. 16) of channel c for the group of 16 tiles of runs[0 .. nr), 16 tiles per vector,
  // straight from x (N, Cin, D / up, H / up, W / up): per row of cells (z0 + a, y0 + b) the 4 cells of
  // each tile along w by masked loads (up = 1: 2 x 32 floats split into even and odd cells by a
  // permute each; up = 2: 3 x 16 source cells, the nearest upsampling), then (B^T (x) B^T (x) B^T) in
  // the blocked transform's order (w, h, d: the same values), stored by put_tiles at stage + q * kStageQ.
  // Plane by plane (the w and h passes in registers), then the d pass from an L1 copy.
  template <int kUp>
  static void x_channel(const WinoWgradPlan& p, const XRun* runs, int nr, int c, Item* stage) {
    const __m512i even = _mm512_set_epi32(30, 28, 26, 24, 22, 20, 18, 16, 14, 12, 10, 8, 6, 4, 2, 0);
    const __m512i odd = _mm512_add_epi32(even, _mm512_set1_epi32(1));
    const int SD = p.D / kUp, SH = p.H / kUp, SW = p.W / kUp;
    const int64_t cs = int64_t(SD) * SH * SW;
    const uintptr_t src = reinterpret_cast<uintptr_t>(p.x + c * cs);  // batch item 0 (rows may lie outside)
    alignas(64) float plane[4][16][16];  // [a][b * 4 + k] after the w and h passes
    for (int a = 0; a < 4; ++a) {
      __m512 r[4][4];  // [b]: up = 1 lanes 0 .. 15, 16 .. 31 from w0 and from w0 + 2; up = 2 cells tw - 1, tw, tw + 1
      for (int b = 0; b < 4; ++b)
        for (int k = 0; k < 4; ++k) r[b][k] = _mm512_setzero_ps();
      for (int i = 0; i < nr; ++i) {
        const XRun& run = runs[i];
        const bool in_a = a >= run.a0 && a < run.a1;
        const int64_t zrow = (int64_t(run.n) * p.Cin * SD + ((run.z0 + a) >> (kUp - 1))) * SH;
        for (int b = 0; b < 4; ++b) {  // fixed bounds, the rows past the grid masked off: r stays in registers
          const bool in = in_a && b >= run.b0 && b < run.b1;
          const uintptr_t at = src + 4 * uint64_t((zrow + ((run.y0 + b) >> (kUp - 1))) * SW + run.w0);
          const uint32_t lm = in ? run.lm : 0, lp = in ? run.lp : 0;
          if (kUp == 1) {
            r[b][0] = _mm512_mask_loadu_ps(r[b][0], __mmask16(lm), reinterpret_cast<const float*>(at));
            r[b][1] = _mm512_mask_loadu_ps(r[b][1], __mmask16(lm >> 16), reinterpret_cast<const float*>(at + 64));
            r[b][2] = _mm512_mask_loadu_ps(r[b][2], __mmask16(lp), reinterpret_cast<const float*>(at + 8));
            r[b][3] = _mm512_mask_loadu_ps(r[b][3], __mmask16(lp >> 16), reinterpret_cast<const float*>(at + 72));
          } else {
            r[b][0] = _mm512_mask_loadu_ps(r[b][0], __mmask16(lm), reinterpret_cast<const float*>(at - 4));
            r[b][1] = _mm512_mask_loadu_ps(r[b][1], __mmask16(in ? run.l1 : 0), reinterpret_cast<const float*>(at));
            r[b][2] = _mm512_mask_loadu_ps(r[b][2], __mmask16(lp), reinterpret_cast<const float*>(at + 4));
          }
          if (!in) continue;
          // the next channel's cells (as gy's: runs of up to 136 bytes H * W apart, which the hardware
          // prefetcher misses)
          const char* next = reinterpret_cast<const char*>(at + 4 * (cs + __builtin_ctz(kUp == 1 ? run.lm : run.l1)));
          _mm_prefetch(next, _MM_HINT_T0), _mm_prefetch(next + 64, _MM_HINT_T0), _mm_prefetch(next + 128, _MM_HINT_T0);
        }
      }
      __m512 v[4][4];  // [b][k]: cell 2tw - 1 + k of tile lane j, then transformed
      for (int b = 0; b < 4; ++b) {
        if (kUp == 1) {
          v[b][0] = _mm512_permutex2var_ps(r[b][0], even, r[b][1]), v[b][1] = _mm512_permutex2var_ps(r[b][0], odd, r[b][1]);
          v[b][2] = _mm512_permutex2var_ps(r[b][2], even, r[b][3]), v[b][3] = _mm512_permutex2var_ps(r[b][2], odd, r[b][3]);
        } else {
          v[b][0] = r[b][0], v[b][1] = v[b][2] = r[b][1], v[b][3] = r[b][2];
        }
        winograd_detail::input_1d(v[b], 1);  // B^T along w
      }
      for (int k = 0; k < 4; ++k) winograd_detail::input_1d(&v[0][k], 4);  // along h
      for (int b = 0; b < 4; ++b)
        for (int k = 0; k < 4; ++k) _mm512_store_ps(plane[a][b * 4 + k], v[b][k]);
    }
    for (int bk = 0; bk < 16; ++bk) {
      __m512 d[4];
      for (int a = 0; a < 4; ++a) d[a] = _mm512_load_ps(plane[a][bk]);
      winograd_detail::input_1d(d, 1);  // along d
      for (int a = 0; a < 4; ++a) Ops::put_tiles(stage + (16 * a + bk) * Ops::kStageQ, d[a]);
    }
  }

  // X~ of the group of 16 tiles of runs[0 .. nr) (from tile i0 of the block) and the 16 channels of
  // block cb into xt (64, K, CB * 16): the channels' transforms into a stage (per position 16 channels x
  // 16 tiles), then per position a transpose into the 16 / kTiles items of 16 channels at rows i0 /
  // kTiles ..; channels past Cin and tiles past the block's last are zero (the buffers may hold NaN
  // bits, and 0 * NaN is NaN).
  template <int kUp>
  static void x_group(const WinoWgradPlan& p, const XRun* runs, int nr, int cb, Item* xt) {
    alignas(64) Item stage[kWinoP * Ops::kStageQ];
    for (int j = 0; j < 16; ++j) {
      if (cb * 16 + j < p.Cin) {
        x_channel<kUp>(p, runs, nr, cb * 16 + j, stage + Ops::slot(j));
      } else {
        for (int q = 0; q < kWinoP; ++q) Ops::put_tiles(stage + q * Ops::kStageQ + Ops::slot(j), _mm512_setzero_ps());
      }
    }
    const int CW = p.CB * 16;
    Item* dst = xt + int64_t(runs[0].i0 / Ops::kTiles) * CW + cb * 16;
    for (int q = 0; q < kWinoP; ++q) Ops::transpose_rows(stage + q * Ops::kStageQ, dst + q * p.xq, CW);
  }

  // The x work of a block: groups of 16 tiles (their runs from xr[gs[g]] on) times channel blocks, unit u
  // = g * CB + cb.
  static void x_unit(const WinoWgradPlan& p, const XRun* xr, const int* gs, int u, Item* xt) {
    const int g = u / p.CB, cb = u % p.CB;
    if (p.up == 2)
      x_group<2>(p, xr + gs[g], gs[g + 1] - gs[g], cb, xt);
    else
      x_group<1>(p, xr + gs[g], gs[g + 1] - gs[g], cb, xt);
  }
  // gs[g] = the first run of group g, gs[groups] = nr; returns the groups.
  static int x_groups(const XRun* xr, int nr, int* gs) {
    int groups = 0;
    for (int i = 0; i < nr; ++i)
      if (i == 0 || xr[i].i0 != xr[i - 1].i0) gs[groups++] = i;
    gs[groups] = nr;
    return groups;
  }

  // C[r][j * 16 ..] (8 rows of ldc, NV vectors) += sum over k < K of g[r * ldg + k] * x[k * ldx + j * 16 ..]:
  // 8 output channels x 16 NV input channels of one position's dW~, in registers over the block;
  // kFirst: C = instead of += (sums from zero: the same bits as adding to a zeroed C).
  template <int NV, bool kFirst>
  static void micro_kernel(int K, const Item* g, int64_t ldg, const Item* x, int64_t ldx, float* C, int64_t ldc) {
    __m512 acc[8][NV];
    for (int r = 0; r < 8; ++r)
      for (int j = 0; j < NV; ++j) acc[r][j] = kFirst ? _mm512_setzero_ps() : _mm512_loadu_ps(C + r * ldc + j * 16);
    for (int k = 0; k < K; ++k) {
      V b[NV];
      for (int j = 0; j < NV; ++j) b[j] = Ops::load(x + k * ldx + j * 16);
      for (int r = 0; r < 8; ++r) {
        const V a = Ops::bcast(g + r * ldg + k);
        for (int j = 0; j < NV; ++j) acc[r][j] = Ops::madd(a, b[j], acc[r][j]);
      }
    }
    for (int r = 0; r < 8; ++r)
      for (int j = 0; j < NV; ++j) _mm512_storeu_ps(C + r * ldc + j * 16, acc[r][j]);
  }

  // dW~[q] (OB * 16, CB * 16) += gt[q] (OB * 16, K of ldk) xt[q] (K, CB * 16) for one position q, K items (=
  // when kFirst).
  template <bool kFirst>
  static void position_gemm(const WinoWgradPlan& p, int q, int K, const Item* xt, const Item* gt, float* dw) {
    const int CW = p.CB * 16, OW = p.OB * 16;
    const Item* xq = xt + q * p.xq;
    const Item* gq = gt + q * p.gq;
    float* cq = dw + q * p.dq;
    // column panels of 3 vectors, the last two of 2 where 3 does not divide (a 1-vector panel has half
    // the FMAs per load), 1 only at 16 input channels
    for (int c0 = 0; c0 < CW;) {
      const int left = (CW - c0) / 16, nv = left == 4 || left == 2 ? 2 : left == 1 ? 1 : 3;
      for (int o0 = 0; o0 < OW; o0 += 8) {
        const Item* g = gq + o0 * p.ldk;
        float* c = cq + int64_t(o0) * CW + c0;
        if (nv == 3)
          micro_kernel<3, kFirst>(K, g, p.ldk, xq + c0, CW, c, CW);
        else if (nv == 2)
          micro_kernel<2, kFirst>(K, g, p.ldk, xq + c0, CW, c, CW);
        else
          micro_kernel<1, kFirst>(K, g, p.ldk, xq + c0, CW, c, CW);
      }
      c0 += nv * 16;
    }
  }

  static void gemm(const WinoWgradPlan& p, int q, int K, const Item* xt, const Item* gt, float* dw, bool first) {
    if (first)
      position_gemm<true>(p, q, K, xt, gt, dw);
    else
      position_gemm<false>(p, q, K, xt, gt, dw);
  }

  // Fills p.dw (winograd_wgrad.h: one dW~, or one per chunk), blocks in order; the first block's GEMMs
  // of a dW~ store (they cover all of it): nothing is zeroed first. Either way every dW~ element sums
  // its blocks in an order the shape fixes, whichever thread runs them.
  static void fill(const WinoWgradPlan& p) {
    const int64_t tiles = p.ntiles(), blocks = (tiles + p.T - 1) / p.T;
    auto block = [&](int64_t b, int* tb, int* K) {
      *tb = int(std::min<int64_t>(p.T, tiles - b * p.T)), *K = (*tb + Ops::kTiles - 1) / Ops::kTiles;
    };
    if (p.chunks == 1) {  // the threads share each block: its items, then its positions
      Item* xt = reinterpret_cast<Item*>(p.xt);
      Item* gt = reinterpret_cast<Item*>(p.gt);
#pragma omp parallel
      for (int64_t b = 0; b < blocks; ++b) {
        int tb = 0, K = 0;
        block(b, &tb, &K);
        XRun xr[kMaxRuns];
        int gs[kMaxRuns / 16 + 1];
        const int xunits = x_groups(xr, x_runs(p, b * p.T, tb, xr), gs) * p.CB;
#pragma omp for schedule(dynamic, 1) nowait
        for (int u = 0; u < xunits; ++u) x_unit(p, xr, gs, u, xt);
        GyRun runs[kMaxRuns];
        const int nruns = gy_runs(p, b * p.T, tb, runs);
#pragma omp for schedule(dynamic, 4)
        for (int o = 0; o < p.Cout; ++o) gy_channel(p, runs, nruns, o, gt);
#pragma omp for schedule(dynamic, 1)
        for (int q = 0; q < kWinoP; ++q) gemm(p, q, K, xt, gt, p.dw, b == 0);
      }
      return;
    }
    // a thread takes whole chunks, in its own scratch
#pragma omp parallel for schedule(dynamic, 1)
    for (int ch = 0; ch < p.chunks; ++ch) {
      float* dw = p.dw + ch * p.dchunk;
      Item* xt = reinterpret_cast<Item*>(p.xt) + omp_get_thread_num() * kWinoP * p.xq;
      Item* gt = reinterpret_cast<Item*>(p.gt) + omp_get_thread_num() * kWinoP * p.gq;
      const int64_t first = ch * blocks / p.chunks;
      for (int64_t b = first; b < (ch + 1) * blocks / p.chunks; ++b) {
        int tb = 0, K = 0;
        block(b, &tb, &K);
        XRun xr[kMaxRuns];
        int gs[kMaxRuns / 16 + 1];
        const int xunits = x_groups(xr, x_runs(p, b * p.T, tb, xr), gs) * p.CB;
        for (int u = 0; u < xunits; ++u) x_unit(p, xr, gs, u, xt);
        GyRun runs[kMaxRuns];
        const int nruns = gy_runs(p, b * p.T, tb, runs);
        for (int o = 0; o < p.Cout; ++o) gy_channel(p, runs, nruns, o, gt);
        for (int q = 0; q < kWinoP; ++q) gemm(p, q, K, xt, gt, dw, b == first);
      }
    }
  }
};

}  // namespace genudc::conv3d_detail
