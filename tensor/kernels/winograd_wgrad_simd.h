// Winograd F(2x2x2, 3x3x3) backward-weights, the AVX-512 driver (winograd_wgrad.h) over the item type
// of its GEMM operands, instantiated in winograd_wgrad_avx512.cpp (fp32) and
// winograd_wgrad_avx512bf16.cpp (bf16 pairs, built with -mavx512bf16). The tile transforms of x (B^T
// per axis: 16 channels per vector, from a per-thread slab of x's rows transposed from NCDHW) and gy (A
// per axis: 16 tiles of a channel per vector, straight from NCDHW) run in fp32 and store through Ops;
// then the 64 per-position GEMMs dW~[p] += dY~[p]^T X~[p] over each block of tiles.
//
// Ops (the item type and its operations):
//   Item, V            an operand item (float, or a uint32_t bf16 pair) and a vector of 16 of them
//   kTiles             tiles per item along the GEMM's K (1, or 2: a pair (tile 2k, tile 2k + 1))
//   put(dst, v, half)  stores the 16 fp32 channels v of one tile as half `half` (0 .. kTiles - 1) of
//                      the 16 items at dst (64-byte aligned)
//   put_pair(dst, v0, v1)  (kTiles = 2) stores tiles 2k (v0) and 2k + 1 (v1) of 16 channels as the 16
//                      items at dst
//   put_tiles(dst, v)  stores 16 consecutive tiles v of one channel as 16 / kTiles items at dst
//   put_tiles2(dst, v0, v1)  (kTiles = 2) stores 32 consecutive tiles (v0 the first 16) as 16 items at dst
//   load(p), bcast(p)  16 items from p, item *p in every lane
//   madd(g, x, acc)    acc += sum over the item's tiles of g * x (16 fp32 lanes)
#pragma once
#include <immintrin.h>
#include <omp.h>

#include "tensor/profiler.h"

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

  // B^T along h of slab column x of one plane (4 rows of cells sy floats apart at col; rows ny .. 3 and
  // columns from cols on, past the grid, read as zero): v[b].
  static void x_column(const float* col, int64_t sy, int ny, int x, int cols, __m512* v) {
    for (int b = 0; b < 4; ++b) v[b] = b < ny && x < cols ? _mm512_load_ps(col + b * sy + x * 16) : _mm512_setzero_ps();
    winograd_detail::input_1d(v, 1);
  }
  // X~[q] (q = (a * 4 + b) * 4 + c) of the tiles tw0 .. tw1 - 1 of one row of tiles and one block of 16
  // channels (block item i0 the first), from the slab's 4 planes already transformed along d (src: the
  // tile row's first cell row, plane stride sz, rows sy, cols = W + 2 columns of cells): per plane a, B^T
  // along h of each column once (the two tiles along w sharing it reuse it in registers), then along w
  // per tile. dst: item 0 of the block at q = 0 for these channels, items CW apart, q-stride qs. Was
  // (to session 17) B^T along w, h, d per tile from its 64 cells: 128 loads, 48 1-D transforms and 64
  // stores of a plane buffer a tile; now ~32 loads and 24 1-D transforms a tile (and the d pass's ~4
  // cells a tile), other sums: new bits.
  static void x_row(const float* src, int64_t sz, int64_t sy, int ny, int cols, int tw0, int tw1, int i0, Item* dst,
                    int CW, int64_t qs) {
    for (int a = 0; a < 4; ++a) {
      const float* pl = src + a * sz;
      __m512 c[6][4];  // the h-transformed columns 2tw .. 2tw + 5
      x_column(pl, sy, ny, 2 * tw0, cols, c[0]);
      x_column(pl, sy, ny, 2 * tw0 + 1, cols, c[1]);
      for (int tw = tw0; tw < tw1;) {
        const int i = i0 + tw - tw0;
        Item* d = dst + int64_t(i / Ops::kTiles) * CW + 16 * a * qs;
        x_column(pl, sy, ny, 2 * tw + 2, cols, c[2]);
        x_column(pl, sy, ny, 2 * tw + 3, cols, c[3]);
        if constexpr (Ops::kTiles == 2) {
          if (i % 2 == 0 && tw + 1 < tw1) {  // both tiles of the item: each position's pairs stored at once
            x_column(pl, sy, ny, 2 * tw + 4, cols, c[4]);
            x_column(pl, sy, ny, 2 * tw + 5, cols, c[5]);
            for (int b = 0; b < 4; ++b) {
              __m512 v0[4] = {c[0][b], c[1][b], c[2][b], c[3][b]}, v1[4] = {c[2][b], c[3][b], c[4][b], c[5][b]};
              winograd_detail::input_1d(v0, 1), winograd_detail::input_1d(v1, 1);  // along w
              for (int k = 0; k < 4; ++k) Ops::put_pair(d + (4 * b + k) * qs, v0[k], v1[k]);
            }
            std::copy(c[4], c[4] + 4, c[0]), std::copy(c[5], c[5] + 4, c[1]);
            tw += 2;
            continue;
          }
        }
        for (int b = 0; b < 4; ++b) {
          __m512 v[4] = {c[0][b], c[1][b], c[2][b], c[3][b]};
          winograd_detail::input_1d(v, 1);
          for (int k = 0; k < 4; ++k) Ops::put(d + (4 * b + k) * qs, v[k], i % Ops::kTiles);
        }
        std::copy(c[2], c[2] + 4, c[0]), std::copy(c[3], c[3] + 4, c[1]);
        ++tw;
      }
    }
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

  // The (A (x) A) along d and h of one group of 16 tiles (the runs from r on with its i0; r advanced past
  // them) of channel src: each of its 2 x 2 rows of gy cells holds its 16 tiles' even and odd cells in 32
  // floats (one run at TW >= 16, two at TW = 8), split by a permute each, then A along w. u[a][b][c]: the
  // tiles' transform before A along h and d; cells past the grid and lanes past the block's tiles zero.
  static void gy_group(const WinoWgradPlan& p, const float* src, const GyRun* runs, int nruns, int* r,
                       __m512 (*u)[2][4]) {
    const __m512i even = _mm512_set_epi32(30, 28, 26, 24, 22, 20, 18, 16, 14, 12, 10, 8, 6, 4, 2, 0);
    const __m512i odd = _mm512_add_epi32(even, _mm512_set1_epi32(1));
    const int64_t sz = int64_t(p.H) * p.W, next_channel = p.D * sz;  // floats
    const int i0 = runs[*r].i0;
    __m512 lo[2][2], hi[2][2];  // [a][b]: lanes 2j, 2j + 1 of (lo, hi) = cells 2tw, 2tw + 1 of tile i0 + j
    for (int a = 0; a < 2; ++a)
      for (int b = 0; b < 2; ++b) lo[a][b] = hi[a][b] = _mm512_setzero_ps();
    for (; *r < nruns && runs[*r].i0 == i0; ++*r) {
      const GyRun& run = runs[*r];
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
    for (int a = 0; a < 2; ++a)
      for (int b = 0; b < 2; ++b)
        output_grad_transform(_mm512_permutex2var_ps(lo[a][b], even, hi[a][b]),
                              _mm512_permutex2var_ps(lo[a][b], odd, hi[a][b]), u[a][b]);
  }
  // v[b][a] = position (a, b, c) of the group's 16 tiles: A along h and d of u's column c.
  static void gy_column(__m512 (*u)[2][4], int c, __m512 (*v)[4]) {
    __m512 w[2][4];
    for (int a = 0; a < 2; ++a) output_grad_transform(u[a][0][c], u[a][1][c], w[a]);
    for (int b = 0; b < 4; ++b) output_grad_transform(w[0][b], w[1][b], v[b]);
  }

  // dY~[q][o][0 .. tb) (fp32 tiles, or bf16 pairs of them) of output channel o, 16 tiles per vector,
  // straight from gy (N, Cout, D, H, W): (A (x) A (x) A) per group of 16 tiles (gy_group, gy_column). bf16:
  // two groups at once where the next run starts the next group, their 32 tiles rounded by one
  // vcvtne2ps2bf16 (the rounding of put_tiles' vcvtneps2bf16: the same bits) and stored as 64 bytes (put_tiles2).
  // gt: (64, OB * 16, ldk).
  static void gy_channel(const WinoWgradPlan& p, const GyRun* runs, int nruns, int o, Item* gt) {
    const float* src = p.gy + o * p.D * int64_t(p.H) * p.W;
    for (int r = 0; r < nruns;) {
      const int i0 = runs[r].i0;
      Item* dst = gt + int64_t(o) * p.ldk + i0 / Ops::kTiles;
      __m512 u[2][2][2][4];  // [group][a][b][c]
      gy_group(p, src, runs, nruns, &r, u[0]);
      if constexpr (Ops::kTiles == 2) {
        if (r < nruns && runs[r].i0 == i0 + 16) {
          gy_group(p, src, runs, nruns, &r, u[1]);
          for (int c = 0; c < 4; ++c) {
            __m512 v0[4][4], v1[4][4];
            gy_column(u[0], c, v0), gy_column(u[1], c, v1);
            for (int b = 0; b < 4; ++b)
              for (int a = 0; a < 4; ++a) Ops::put_tiles2(dst + ((a * 4 + b) * 4 + c) * p.gq, v0[b][a], v1[b][a]);
          }
          continue;
        }
      }
      for (int c = 0; c < 4; ++c) {
        __m512 v[4][4];
        gy_column(u[0], c, v);
        for (int b = 0; b < 4; ++b)
          for (int a = 0; a < 4; ++a) Ops::put_tiles(dst + ((a * 4 + b) * 4 + c) * p.gq, v[b][a]);
      }
    }
  }

  // A block's tiles within one (n, td): tiles t0 .. t1 - 1, rows of tiles th0 .. th1 (inclusive).
  struct XSegment {
    int64_t t0, t1;
    int n, td, th0, th1;
  };

  // The segments of the block's tiles t0 .. t0 + tb - 1, in order; returns their count.
  static int x_segments(const WinoWgradPlan& p, int64_t t0, int tb, XSegment* segs) {
    const int64_t plane = int64_t(p.TH) * p.TW;  // tiles per (n, td)
    int count = 0;
    for (int64_t t = t0; t < t0 + tb;) {
      const int64_t end = std::min(t0 + tb, (t / plane + 1) * plane);
      const int64_t nd = t / plane;  // n * TD + td
      segs[count++] = {t, end, int(nd / p.TD), int(nd % p.TD), int(t % plane / p.TW), int((end - 1) % plane / p.TW)};
      t = end;
    }
    return count;
  }

  // X~ of a segment's tiles for the 16 channels of block cb (item rows from the block's first tile tb0),
  // from x as it is (NCDHW): its cell rows (z = 2td - 1 .. 2td + 2, y = 2th0 - 1 .. 2th1 + 2) transposed
  // once into a channel-blocked slab (4, rows, W + 2, 16) with zero margins, plane by plane (the planes
  // of a row first, x read z-strided, was slower: 64 -> 64 16^3 N = 16 bwdw fp32 27.3 / 27.0 -> 29.0 ms,
  // bf16 16.1 / 15.9 -> 17.5, bench ops --split, 1 thread under chrt), its cells
  // transformed along d (B^T over the 4 planes, in place, planes past the grid zero), then x_row per row
  // of tiles. up = 2: each source row transposed once and its cells written twice (the
  // nearest upsampling). The slab (per thread) replaces pack_grid's copy of all of x: the rows of a td are
  // transposed for each of the two td that read them, but the grid's round trip through memory is gone,
  // and x_row reads a slab just written (cache-resident: prefetching the tile 4 on, as the grid had
  // needed, measured 0-10 % slower).
  static void x_segment(const WinoWgradPlan& p, const XSegment& sg, int cb, int64_t tb0, int tb, Item* xt,
                        float* slab) {
    const int CW = p.CB * 16, rows = 2 * (sg.th1 - sg.th0) + 4, cnt = std::min(16, p.Cin - cb * 16);
    const int SD = p.D / p.up, SH = p.H / p.up, SW = p.W / p.up;
    const int64_t sy = int64_t(p.W + 2) * 16, sz = rows * sy, cs = int64_t(SD) * SH * SW;
    const int nz = std::min(4, p.D + 2 - 2 * sg.td);  // planes z <= D (the rest: past the zero margin, read as zero)
    float* tmp = slab + 4 * sz;  // up = 2: one transposed source row
    const float* xc = p.x + (int64_t(sg.n) * p.Cin + cb * 16) * cs;
    const int ry = std::min(rows, p.H + 2 - 2 * sg.th0);  // rows y <= H (the rest: read by no tile, x_row's ny)
    for (int a = 0; a < nz; ++a) {  // plane by plane: each channel's rows of a plane are contiguous in x
      const int z = 2 * sg.td - 1 + a;
      for (int yy = 0; yy < ry; ++yy) {
        const int y = 2 * sg.th0 - 1 + yy;
        float* row = slab + a * sz + yy * sy;
        if (z < 0 || z == p.D || y < 0 || y == p.H || cnt < 16) std::fill(row, row + sy, 0.0f);
        if (z < 0 || z == p.D || y < 0 || y == p.H) continue;
        std::fill(row, row + 16, 0.0f), std::fill(row + sy - 16, row + sy, 0.0f);
        const float* src = xc + (int64_t(z / p.up) * SH + y / p.up) * SW;
        if (p.up == 1) {
          transpose_row(src, cs, p.W, cnt, 16, row + 16);
        } else {
          transpose_row(src, cs, SW, cnt, 16, tmp);
          for (int w = 0; w < p.W; ++w) std::copy(tmp + w / 2 * 16, tmp + w / 2 * 16 + 16, row + (w + 1) * 16);
        }
      }
    }
    for (int64_t cell = 0; cell < ry * sy; cell += 16) {  // B^T along d over the 4 planes, in place
      __m512 v[4];
      for (int a = 0; a < 4; ++a) v[a] = a < nz ? _mm512_load_ps(slab + a * sz + cell) : _mm512_setzero_ps();
      winograd_detail::input_1d(v, 1);
      for (int a = 0; a < 4; ++a) _mm512_store_ps(slab + a * sz + cell, v[a]);
    }
    const int64_t plane0 = sg.t0 - sg.t0 % (int64_t(p.TH) * p.TW);  // tile (n, td, 0, 0)
    for (int th = sg.th0; th <= sg.th1; ++th) {
      const int64_t r0 = plane0 + int64_t(th) * p.TW;  // tile (n, td, th, 0)
      const int tw0 = int(std::max(sg.t0, r0) - r0), tw1 = int(std::min(sg.t1, r0 + p.TW) - r0);
      x_row(slab + 2 * (th - sg.th0) * sy, sz, sy, std::min(4, p.H + 2 - 2 * th), p.W + 2, tw0, tw1,
            int(r0 + tw0 - tb0), xt + cb * 16, CW, p.xq);
    }
    if (sg.t1 == tb0 + tb && tb % Ops::kTiles)  // the last item's halves past the block's last tile: zero
      for (int q = 0; q < kWinoP; ++q)
        Ops::put(xt + q * p.xq + tb / Ops::kTiles * CW + cb * 16, _mm512_setzero_ps(), tb % Ops::kTiles);
  }

  // The x work of a block: its segments times the channel blocks, unit u = s * CB + cb.
  static void x_unit(const WinoWgradPlan& p, const XSegment* segs, int u, int64_t tb0, int tb, Item* xt,
                     float* slab) {
    x_segment(p, segs[u / p.CB], u % p.CB, tb0, tb, xt, slab);
  }

  // dY~'s rows of the channel tail (Cout .. OB * 16), read by the GEMMs into dW~ rows nobody reads: zero.
  static void zero_gy_tail(const WinoWgradPlan& p, Item* gt) {
    for (int q = 0; q < kWinoP; ++q)
      std::fill(gt + q * p.gq + p.Cout * p.ldk, gt + q * p.gq + p.OB * 16 * p.ldk, Item(0));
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
  // when kFirst), its rows o0 .. o1 - 1 (multiples of 8).
  template <bool kFirst>
  static void position_gemm(const WinoWgradPlan& p, int q, int K, const Item* xt, const Item* gt, float* dw, int o0,
                            int o1) {
    const int CW = p.CB * 16;
    const Item* xq = xt + q * p.xq;
    const Item* gq = gt + q * p.gq;
    float* cq = dw + q * p.dq;
    // column panels of 3 vectors, the last two of 2 where 3 does not divide (a 1-vector panel has half
    // the FMAs per load), 1 only at 16 input channels
    for (int c0 = 0; c0 < CW;) {
      const int left = (CW - c0) / 16, nv = left == 4 || left == 2 ? 2 : left == 1 ? 1 : 3;
      for (int o = o0; o < o1; o += 8) {
        const Item* g = gq + o * p.ldk;
        float* c = cq + int64_t(o) * CW + c0;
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

  static void gemm(const WinoWgradPlan& p, int q, int K, const Item* xt, const Item* gt, float* dw, bool first,
                   int o0 = 0, int o1 = -1) {
    if (o1 < 0) o1 = p.OB * 16;
    if (first)
      position_gemm<true>(p, q, K, xt, gt, dw, o0, o1);
    else
      position_gemm<false>(p, q, K, xt, gt, dw, o0, o1);
  }

  // Fills p.dw (winograd_wgrad.h: one dW~, or one per chunk), blocks in order; the first block's GEMMs
  // of a dW~ store (they cover all of it): nothing is zeroed first. Either way every dW~ element sums
  // its blocks in an order the shape fixes, whichever thread runs them.
  static void fill(const WinoWgradPlan& p) {
    const int64_t tiles = p.ntiles(), blocks = (tiles + p.T - 1) / p.T;
    auto block = [&](int64_t b, int* tb, int* K) {
      *tb = int(std::min<int64_t>(p.T, tiles - b * p.T)), *K = (*tb + Ops::kTiles - 1) / Ops::kTiles;
    };
    const profiler::Region region(!std::is_same_v<Item, float> ? "conv3d.winograd_wgrad_bf16" : "conv3d.winograd_wgrad");
    if (p.chunks == 1) {  // the threads share each block's X~; a thread owns its rows of dY~ and dW~
      Item* xt = reinterpret_cast<Item*>(p.xt);
      Item* gt = reinterpret_cast<Item*>(p.gt);
      zero_gy_tail(p, gt);
#pragma omp parallel firstprivate(region)
      {
        float* slab = thread_scratch(p.slab_floats);
        int o0 = 0, o1 = 0;
        winograd_wgrad_rows(p, omp_get_thread_num(), omp_get_num_threads(), &o0, &o1);
        for (int64_t b = 0; b < blocks; ++b) {
          int tb = 0, K = 0;
          block(b, &tb, &K);
          XSegment segs[kMaxRuns + 1];
          const int xunits = x_segments(p, b * p.T, tb, segs) * p.CB;
#pragma omp for schedule(dynamic, 1) nowait
          for (int u = 0; u < xunits; ++u) x_unit(p, segs, u, b * p.T, tb, xt, slab);
          GyRun runs[kMaxRuns];
          const int nruns = gy_runs(p, b * p.T, tb, runs);
          for (int o = o0; o < std::min(o1, p.Cout); ++o) gy_channel(p, runs, nruns, o, gt);
#pragma omp barrier
          for (int q = 0; q < kWinoP; ++q) gemm(p, q, K, xt, gt, p.dw, b == 0, o0, o1);
#pragma omp barrier
        }
      }
      return;
    }
    // a thread takes a contiguous run of whole chunks (schedule(static): the batch items thread_share
    // gives it in the ops before and after), its X~, dY~ and slab in thread_scratch
#pragma omp parallel for schedule(static) firstprivate(region)
    for (int ch = 0; ch < p.chunks; ++ch) {
      float* dw = p.dw + ch * p.dchunk;
      float* own = thread_scratch(kWinoP * (p.xq + p.gq) + p.slab_floats);
      Item* xt = reinterpret_cast<Item*>(own);
      Item* gt = reinterpret_cast<Item*>(own + kWinoP * p.xq);
      float* slab = own + kWinoP * (p.xq + p.gq);
      zero_gy_tail(p, gt);
      const int64_t first = ch * blocks / p.chunks;
      for (int64_t b = first; b < (ch + 1) * blocks / p.chunks; ++b) {
        int tb = 0, K = 0;
        block(b, &tb, &K);
        XSegment segs[kMaxRuns + 1];
        const int xunits = x_segments(p, b * p.T, tb, segs) * p.CB;
        for (int u = 0; u < xunits; ++u) x_unit(p, segs, u, b * p.T, tb, xt, slab);
        GyRun runs[kMaxRuns];
        const int nruns = gy_runs(p, b * p.T, tb, runs);
        for (int o = 0; o < p.Cout; ++o) gy_channel(p, runs, nruns, o, gt);
        for (int q = 0; q < kWinoP; ++q) gemm(p, q, K, xt, gt, dw, b == first);
      }
    }
  }
};

}  // namespace genudc::conv3d_detail
