// Winograd F(2x2x2, 3x3x3) backward-weights (winograd_wgrad.h): packs x and gy into 16-channel blocked
// grids, has the AVX-512 kernel fill the per-chunk dW~ (winograd_wgrad_avx512.cpp), then sums the chunks
// in a fixed order and applies G^T per axis into gw.
#include "winograd_wgrad.h"

#include <omp.h>

#include <algorithm>

#include "bf16.h"
#include "conv3d_pack.h"

namespace genudc::conv3d_detail {

namespace {

// G^T (3 x 4) of F(2, 3): rows (1, 1/2, 1/2, 0), (0, 1/2, -1/2, 0), (0, 1/2, 1/2, 1), on rows of 16
// channels: 4 rows at stride s -> 3 at stride s.
inline void weight_transform_t(const float* m, int s, float* g) {
  for (int j = 0; j < 16; ++j) {
    const float h = 0.5f * (m[s + j] + m[2 * s + j]);
    g[j] = m[j] + h, g[s + j] = 0.5f * (m[s + j] - m[2 * s + j]), g[2 * s + j] = h + m[3 * s + j];
  }
}

// g[27][16] = (G^T (x) G^T (x) G^T) m for m[64][16] (q = (a * 4 + b) * 4 + c), 16 channels at a time.
void weight_grad_rows(const float* m, float* g) {
  float u[4][4][3][16], v[4][3][3][16];
  for (int a = 0; a < 4; ++a)
    for (int b = 0; b < 4; ++b) weight_transform_t(m + (a * 4 + b) * 4 * 16, 16, u[a][b][0]);
  for (int a = 0; a < 4; ++a)
    for (int k = 0; k < 3; ++k) weight_transform_t(u[a][0][k], 3 * 16, v[a][0][k]);
  for (int j = 0; j < 3; ++j)
    for (int k = 0; k < 3; ++k) weight_transform_t(v[0][j][k], 9 * 16, g + (j * 3 + k) * 16);
}

// Tiles per block: the block's transforms (64 x T x (Cin + Cout) floats) near 4 MiB, within [32, 128]
// (1 thread, CPU time: T = 16 .. 128 within 5 % of each other at 32 -> 32 48^3 and 128 -> 128 16^3),
// and at most a quarter of the tiles (rounded up to 16), so that small shapes still have 4 chunks.
int tiles_per_block(int CB, int OB, int64_t tiles) {
  const int64_t quarter = (tiles + 63) / 64 * 16;
  return int(std::min<int64_t>(std::clamp(16384 / ((CB + OB) * 16) / 16 * 16, 32, 128), std::max<int64_t>(quarter, 16)));
}

// The chunks: 4 (2 threads: a second pair of chunks evens out a preempted thread), fewer where their
// dW~ (64 * Cin * Cout floats each) would pass 16 MiB together, but 2 at least (2 threads); never
// more than the blocks. The shape alone fixes them.
int chunk_count(int64_t blocks, int64_t part_floats) {
  const int64_t budget = (int64_t(16) << 20) / 4;  // floats
  return int(std::min<int64_t>(blocks, std::clamp<int64_t>(budget / part_floats, 2, 4)));
}

}  // namespace

// The dispatch rule, measured against the direct kernel (genudc bench ops --threads 1 --clock cpu
// --split, Winograd forced off / on in one binary, loaded machine; docs/kernels.md "Session 9"): faster
// on every accepted shape up to 128 x 128 channels (1.2x at 64 -> 64 8^3 and 4^3 N = 8, 1.3x at 16 -> 16
// 32^3 N = 4, 1.6-2.1x at 32 .. 128 channels from 8^3 N = 4 up), 1.45x at 128 -> 256 8^3 N = 16, 1.15x
// at 192 -> 192 8^3 N = 4, but 1.0x at 256 -> 256 (4^3 N = 16 and 8^3 N = 4): there the per-chunk dW~
// (16 MiB) streams through memory once per block of tiles.
constexpr int64_t kMaxChannelPairs = 192 * 192;

bool winograd_wgrad_accepts(const Conv3dShape& s) {
  return s.K == 3 && s.stride == 1 && s.pad == 1 && s.Cin >= 16 && s.Cout >= 16 && s.N > 0 && s.D > 0 &&
         s.H > 0 && s.W > 0;
}

// And at least 256 tiles (2^3 outputs each, over the batch): below, the per-chunk dW~ (2 .. 4 of 64 Cin
// Cout floats, up to 16 MiB) outweighs the work it saves. In fp32 Winograd measured 1.2x faster there
// (64 -> 64 8^3 and 4^3 N = 8: 64 tiles), but it raised paper-64's diffusion batch-1 peak RSS by 25 MiB
// (928 -> 953 MiB against PyTorch's 1313: the <= 0.70 memory target of issue 13); in bf16 the direct
// kernel is faster there anyway. In bf16 (the same rule), measured against both the direct bf16
// backward-weights and the fp32 Winograd (genudc bench ops --threads 1 --clock cpu --precision bf16
// --split, bwdw row, the bf16 Winograd forced off / on in one binary, 2 rounds, best of each, loaded machine; docs/kernels.md "Session 10"): direct bf16 /
// bf16 Winograd 1.67x at 64 -> 64 32^3 and 128 -> 128 16^3 N = 4, 1.72x at 64 -> 64 16^3 N = 16, 1.35x at
// 128 -> 128 8^3 N = 16, 1.41x at 32 -> 32 64^3, 1.42x at 16 -> 16 32^3 N = 4, 1.50x at 32 -> 32 8^3 N = 4
// (256 tiles), and 1.18-1.45x faster than the fp32 Winograd there; but 0.82x at 64 -> 64 8^3 and 0.79x
// at 4^3 N = 8 (64 tiles: blocks of 16 tiles, 8 pairs per GEMM). Above 192 x 192 channels the fp32
// bound holds too (256 -> 256 4^3 N = 16: 1.01x the direct bf16).
constexpr int64_t kMinTiles = 256;

bool winograd_wgrad_preferred(const Conv3dShape& s) {
  const int64_t tiles = int64_t(s.N) * ((s.D + 1) / 2) * ((s.H + 1) / 2) * ((s.W + 1) / 2);
  return winograd_wgrad_accepts(s) && int64_t(s.Cin) * s.Cout <= kMaxChannelPairs && tiles >= kMinTiles;
}

namespace {
void run_winograd_wgrad(const Conv3dShape& s, const float* x, const float* gy, float* gw, int up, bool bf16) {
  WinoWgradPlan p;
  Workspace x_ws(0), gy_ws(0);
  const BlockedGrid xg = pack_grid(x, s.N, s.Cin, s.D, s.H, s.W, 16, 1, x_ws, up);
  const BlockedGrid gg = pack_grid(gy, s.N, s.Cout, s.D, s.H, s.W, 16, 0, gy_ws);
  p.x = xg.data, p.gy = gg.data, p.N = s.N, p.D = s.D, p.H = s.H, p.W = s.W, p.CB = xg.NB, p.OB = gg.NB;
  p.TD = (s.D + 1) / 2, p.TH = (s.H + 1) / 2, p.TW = (s.W + 1) / 2;
  p.T = tiles_per_block(p.CB, p.OB, p.ntiles());
  const int CW = p.CB * 16, OW = p.OB * 16, threads = omp_get_max_threads();
  const int64_t part = int64_t(kWinoP) * OW * CW;
  p.chunks = chunk_count((p.ntiles() + p.T - 1) / p.T, part);
  const int64_t K = bf16 ? (p.T + 1) / 2 : p.T;  // items per position: pairs of tiles in bf16
  p.xq = K * CW + 16, p.gq = K * OW + 16;
  Workspace part_ws(part * p.chunks), xt_ws(kWinoP * p.xq * threads), gt_ws(kWinoP * p.gq * threads);
  p.part = part_ws.data, p.xt = xt_ws.data, p.gt = gt_ws.data;
  bf16 ? winograd_wgrad_parts_avx512bf16(p) : winograd_wgrad_parts_avx512(p);
  // gw[o][c] += G^T (sum over chunks, in chunk order, of dW~[.][o][c])
  const profiler::Region region("conv3d.winograd_wgrad_sum");
#pragma omp parallel for schedule(static) firstprivate(region)
  for (int o = 0; o < s.Cout; ++o) {
    float m[kWinoP * 16];  // dW~[q][o][c0 .. c0 + 16)
    for (int c0 = 0; c0 < s.Cin; c0 += 16) {
      for (int q = 0; q < kWinoP; ++q) {
        float* mq = m + q * 16;
        const float* first = p.part + (int64_t(q) * OW + o) * CW + c0;
        std::copy(first, first + 16, mq);
        for (int ch = 1; ch < p.chunks; ++ch)
          for (int j = 0; j < 16; ++j) mq[j] += first[ch * part + j];
      }
      float g[27 * 16];
      weight_grad_rows(m, g);
      for (int c = c0; c < std::min(s.Cin, c0 + 16); ++c)
        for (int k = 0; k < 27; ++k) gw[(int64_t(o) * s.Cin + c) * 27 + k] += g[k * 16 + c - c0];
    }
  }
}

}  // namespace

void winograd_wgrad(const Conv3dShape& s, const float* x, const float* gy, float* gw, int up) {
  run_winograd_wgrad(s, x, gy, gw, up, false);
}

bool winograd_wgrad_bf16(const Conv3dShape& s, const float* x, const float* gy, float* gw) {
  if (!has_avx512_bf16() || !winograd_wgrad_accepts(s)) return false;
  run_winograd_wgrad(s, x, gy, gw, 1, true);
  return true;
}

}  // namespace genudc::conv3d_detail
