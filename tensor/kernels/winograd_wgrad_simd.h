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

  // X~[q][row] (q = (a * 4 + b) * 4 + c) of one tile and one block of 16 channels: (B^T (x) B^T (x) B^T) of
  // its 4 x 4 x 4 cells, cells past the grid zero. dst: the tile's items at q = 0 (its half `half`),
  // q-stride qs. Plane by plane (16 registers: the w and h passes), then the d pass from an L1 copy:
  // the whole cube in one array (64 vectors) went through the stack on every pass.
  static void x_tile(const float* src, int64_t sz, int64_t sy, int nz, int ny, int nx, Item* dst, int64_t qs,
                     int half) {
    alignas(64) float plane[4][16][16];  // [a][b * 4 + c] after the w and h passes
    x_planes(src, sz, sy, nz, ny, nx, plane);
    for (int bc = 0; bc < 16; ++bc) {
      __m512 d[4];
      x_depth(plane, bc, d);
      for (int a = 0; a < 4; ++a) Ops::put(dst + (16 * a + bc) * qs, d[a], half);
    }
  }
  // The same for both tiles of one item (kTiles = 2: tile 2k at src0, 2k + 1 at src1, nx1 the second's
  // cells along w): each position's 16 pairs rounded and interleaved at once (Ops::put_pair), one store,
  // where put writes each half with a widening and a 16-bit masked store (docs/kernels.md, "Session 13").
  static void x_tile_pair(const float* src0, const float* src1, int64_t sz, int64_t sy, int nz, int ny, int nx,
                          int nx1, Item* dst, int64_t qs) {
    alignas(64) float plane[2][4][16][16];
    x_planes(src0, sz, sy, nz, ny, nx, plane[0]);
    x_planes(src1, sz, sy, nz, ny, nx1, plane[1]);
    for (int bc = 0; bc < 16; ++bc) {
      __m512 d0[4], d1[4];
      x_depth(plane[0], bc, d0);
      x_depth(plane[1], bc, d1);
      for (int a = 0; a < 4; ++a) Ops::put_pair(dst + (16 * a + bc) * qs, d0[a], d1[a]);
    }
  }
  // x_tile's w and h passes of the 4 planes into plane[a][b * 4 + c], and its d pass of column bc.
  static void x_planes(const float* src, int64_t sz, int64_t sy, int nz, int ny, int nx, float (*plane)[16][16]) {
    const __m512 zero = _mm512_setzero_ps();
    for (int a = 0; a < 4; ++a) {
      __m512 v[4][4];
      for (int b = 0; b < 4; ++b)
        for (int c = 0; c < 4; ++c)
          v[b][c] = (a < nz && b < ny && c < nx) ? _mm512_load_ps(src + a * sz + b * sy + c * 16) : zero;
      for (int b = 0; b < 4; ++b) winograd_detail::input_1d(v[b], 1);   // B^T along w
      for (int c = 0; c < 4; ++c) winograd_detail::input_1d(&v[0][c], 4);  // along h
      for (int b = 0; b < 4; ++b)
        for (int c = 0; c < 4; ++c) _mm512_store_ps(plane[a][b * 4 + c], v[b][c]);
    }
  }
  static void x_depth(const float (*plane)[16][16], int bc, __m512* d) {
    for (int a = 0; a < 4; ++a) d[a] = _mm512_load_ps(plane[a][bc]);
    winograd_detail::input_1d(d, 1);  // along d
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
  // once into a channel-blocked slab (4, rows, W + 2, 16) with zero margins, then x_tile on it. up = 2:
  // each source row transposed once and its cells written twice (the nearest upsampling). The slab
  // (per thread) replaces pack_grid's copy of all of x: the rows of a td are transposed for each of the
  // two td that read them, but the grid's round trip through memory is gone, and x_tile reads a slab
  // just written (cache-resident: prefetching the tile 4 on, as the grid had needed, measured 0-10 %
  // slower).
  static void x_segment(const WinoWgradPlan& p, const XSegment& sg, int cb, int64_t tb0, int tb, Item* xt,
                        float* slab) {
    const int CW = p.CB * 16, rows = 2 * (sg.th1 - sg.th0) + 4, cnt = std::min(16, p.Cin - cb * 16);
    const int SD = p.D / p.up, SH = p.H / p.up, SW = p.W / p.up;
    const int64_t sy = int64_t(p.W + 2) * 16, sz = rows * sy, cs = int64_t(SD) * SH * SW;
    float* tmp = slab + 4 * sz;  // up = 2: one transposed source row
    const float* xc = p.x + (int64_t(sg.n) * p.Cin + cb * 16) * cs;
    for (int a = 0; a < 4; ++a) {
      const int z = 2 * sg.td - 1 + a;
      for (int yy = 0; yy < rows; ++yy) {
        const int y = 2 * sg.th0 - 1 + yy;
        float* row = slab + a * sz + yy * sy;
        if (z > p.D || y > p.H) continue;  // past the zero margin: read by no tile (x_tile's nz, ny)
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
    const int nz = std::min(4, p.D + 2 - 2 * sg.td);
    for (int64_t t = sg.t0; t < sg.t1;) {
      const int i = int(t - tb0), tw = int(t % p.TW), th = int(t / p.TW % p.TH);
      const float* src = slab + 2 * (th - sg.th0) * sy + 2 * tw * 16;
      const int ny = std::min(4, p.H + 2 - 2 * th), nx = std::min(4, p.W + 2 - 2 * tw);
      Item* dst = xt + i / Ops::kTiles * CW + cb * 16;
      if constexpr (Ops::kTiles == 2) {
        if (i % 2 == 0 && t + 1 < sg.t1 && tw + 1 < p.TW) {  // both tiles of the item, in one row of tiles
          const int nx1 = std::min(4, p.W - 2 * tw);
          x_tile_pair(src, src + 32, sz, sy, nz, ny, nx, nx1, dst, p.xq);
          t += 2;
          continue;
        }
      }
      x_tile(src, sz, sy, nz, ny, nx, dst, p.xq, i % Ops::kTiles);
      ++t;
    }
    if (sg.t1 == tb0 + tb && tb % Ops::kTiles)  // the last item's halves past the block's last tile: zero
      for (int q = 0; q < kWinoP; ++q)
        Ops::put(xt + q * p.xq + tb / Ops::kTiles * CW + cb * 16, _mm512_setzero_ps(), tb % Ops::kTiles);
  }

  // The x work of a block: its segments times the channel blocks, unit u = s * CB + cb.
  static void x_unit(const WinoWgradPlan& p, const XSegment* segs, int u, int64_t tb0, int tb, Item* xt) {
    float* slab = p.slab + omp_get_thread_num() * p.slab_floats;
    x_segment(p, segs[u / p.CB], u % p.CB, tb0, tb, xt, slab);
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
    const profiler::Region region(!std::is_same_v<Item, float> ? "conv3d.winograd_wgrad_bf16" : "conv3d.winograd_wgrad");
    if (p.chunks == 1) {  // the threads share each block: its items, then its positions
      Item* xt = reinterpret_cast<Item*>(p.xt);
      Item* gt = reinterpret_cast<Item*>(p.gt);
#pragma omp parallel firstprivate(region)
      for (int64_t b = 0; b < blocks; ++b) {
        int tb = 0, K = 0;
        block(b, &tb, &K);
        XSegment segs[kMaxRuns + 1];
        const int xunits = x_segments(p, b * p.T, tb, segs) * p.CB;
#pragma omp for schedule(dynamic, 1) nowait
        for (int u = 0; u < xunits; ++u) x_unit(p, segs, u, b * p.T, tb, xt);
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
#pragma omp parallel for schedule(dynamic, 1) firstprivate(region)
    for (int ch = 0; ch < p.chunks; ++ch) {
      float* dw = p.dw + ch * p.dchunk;
      Item* xt = reinterpret_cast<Item*>(p.xt) + omp_get_thread_num() * p.xt_slot;
      Item* gt = reinterpret_cast<Item*>(p.gt) + omp_get_thread_num() * p.gt_slot;
      const int64_t first = ch * blocks / p.chunks;
      for (int64_t b = first; b < (ch + 1) * blocks / p.chunks; ++b) {
        int tb = 0, K = 0;
        block(b, &tb, &K);
        XSegment segs[kMaxRuns + 1];
        const int xunits = x_segments(p, b * p.T, tb, segs) * p.CB;
        for (int u = 0; u < xunits; ++u) x_unit(p, segs, u, b * p.T, tb, xt);
        GyRun runs[kMaxRuns];
        const int nruns = gy_runs(p, b * p.T, tb, runs);
        for (int o = 0; o < p.Cout; ++o) gy_channel(p, runs, nruns, o, gt);
        for (int q = 0; q < kWinoP; ++q) gemm(p, q, K, xt, gt, dw, b == first);
      }
    }
  }
};

}  // namespace genudc::conv3d_detail
