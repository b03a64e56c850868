// Winograd F(2x2x2, 3x3x3) backward-weights (winograd_wgrad.h): packs x and gy into 16-channel blocked
// grids, has the AVX-512 kernel fill dW~ (winograd_wgrad_simd.h), then applies G^T per axis into gw.
#include "winograd_wgrad.h"

#include <omp.h>

#include <algorithm>

#include "bf16.h"
#include "conv3d_pack.h"

namespace genudc::conv3d_detail {

namespace {

// G^T (3 x 4) of F(2, 3): rows (1, 1/2, 1/2, 0), (0, 1/2, -1/2, 0), (0, 1/2, 1/2, 1), on rows of 16
// channels: 4 rows at stride ms -> 3 at stride gs.
inline void weight_transform_t(const float* m, int64_t ms, float* g, int gs) {
  for (int j = 0; j < 16; ++j) {
    const float h = 0.5f * (m[ms + j] + m[2 * ms + j]);
    g[j] = m[j] + h, g[gs + j] = 0.5f * (m[ms + j] - m[2 * ms + j]), g[2 * gs + j] = h + m[3 * ms + j];
  }
}

// g[27][16] = (G^T (x) G^T (x) G^T) m for the rows of 16 channels m[q * qs] (q = (a * 4 + b) * 4 + c).
void weight_grad_rows(const float* m, int64_t qs, float* g) {
  float u[4][4][3][16], v[4][3][3][16];
  for (int a = 0; a < 4; ++a)
    for (int b = 0; b < 4; ++b) weight_transform_t(m + (a * 4 + b) * 4 * qs, qs, u[a][b][0], 16);
  for (int a = 0; a < 4; ++a)
    for (int k = 0; k < 3; ++k) weight_transform_t(u[a][0][k], 3 * 16, v[a][0][k], 3 * 16);
  for (int j = 0; j < 3; ++j)
    for (int k = 0; k < 3; ++k) weight_transform_t(v[0][j][k], 9 * 16, g + (j * 3 + k) * 16, 9 * 16);
}

// Tiles per block, kTiles per item (1 fp32, 2 bf16). Per tile a block moves its transforms twice (written,
// then read by the GEMMs: 2 * 64 * (Cin + Cout) items) and per block dW~ twice (2 * 64 * Cin * Cout
// floats): balanced at Cin * Cout / (Cin + Cout) items per position, taken within [64, 128] (fewer
// items per GEMM load its C more often per FMA); at most the tiles. 1 thread, CPU time, fp32 / bf16 ms:
// 128 -> 128 16^3 N = 4 T = 64: 28.3 / 17.8, T = 128: 29.6 / 17.4, T = 256: 35.0 / 18.0; 256 -> 256 4^3
// N = 16 (128 tiles) T = 64: 10.5-11.4 / 7.5, T = 128: 9.2-10.7 / 6.9, T = 256: - / 6.8.
int tiles_per_block(int CB, int OB, int64_t tiles, int kTiles) {
  const int items = std::clamp(CB * OB * 16 / (CB + OB) / 16 * 16, 64, 128);
  return int(std::min<int64_t>(int64_t(items) * kTiles, (tiles + 15) / 16 * 16));
}

// The plan's extents and tiles (2^3 outputs each: ceil(extent / 2) per axis) for s.
WinoWgradPlan plan_tiles(const Conv3dShape& s) {
  WinoWgradPlan p;
  p.N = s.N, p.D = s.D, p.H = s.H, p.W = s.W;
  p.TD = (s.D + 1) / 2, p.TH = (s.H + 1) / 2, p.TW = (s.W + 1) / 2;
  return p;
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
  return winograd_wgrad_accepts(s) && int64_t(s.Cin) * s.Cout <= kMaxChannelPairs && plan_tiles(s).ntiles() >= kMinTiles;
}

namespace {
void run_winograd_wgrad(const Conv3dShape& s, const float* x, const float* gy, float* gw, int up, bool bf16) {
  WinoWgradPlan p = plan_tiles(s);
  Workspace x_ws(0), gy_ws(0);
  const BlockedGrid xg = pack_grid(x, s.N, s.Cin, s.D, s.H, s.W, 16, 1, x_ws, up);
  const BlockedGrid gg = pack_grid(gy, s.N, s.Cout, s.D, s.H, s.W, 16, 0, gy_ws);
  p.x = xg.data, p.gy = gg.data, p.CB = xg.NB, p.OB = gg.NB;
  p.T = tiles_per_block(p.CB, p.OB, p.ntiles(), bf16 ? 2 : 1);
  const int CW = p.CB * 16, OW = p.OB * 16;
  const int64_t K = bf16 ? (p.T + 1) / 2 : p.T;  // items per position: pairs of tiles in bf16
  p.xq = K * CW + 16, p.gq = K * OW + 16, p.dq = int64_t(OW) * CW + 16;
  Workspace dw_ws(kWinoP * p.dq), xt_ws(kWinoP * p.xq), gt_ws(kWinoP * p.gq);
  p.dw = dw_ws.data, p.xt = xt_ws.data, p.gt = gt_ws.data;
  bf16 ? winograd_wgrad_dw_avx512bf16(p) : winograd_wgrad_dw_avx512(p);
  // gw[o][c] += G^T dW~[.][o][c]
  const profiler::Region region("conv3d.winograd_wgrad_gt");
#pragma omp parallel for schedule(static) firstprivate(region)
  for (int o = 0; o < s.Cout; ++o) {
    for (int c0 = 0; c0 < s.Cin; c0 += 16) {
      float g[27 * 16];
      weight_grad_rows(p.dw + int64_t(o) * CW + c0, p.dq, g);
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
