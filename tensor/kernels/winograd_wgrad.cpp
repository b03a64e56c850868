// Winograd F(2x2x2, 3x3x3) backward-weights (winograd_wgrad.h): has the AVX-512 kernel fill dW~ from x
// and gy as they are (NCDHW; winograd_wgrad_simd.h), then applies G^T per axis into gw.
#include "winograd_wgrad.h"

#include <omp.h>

#include <algorithm>

#include "bf16.h"
#include "conv3d_pack.h"
#include "transpose8.h"

namespace genudc::conv3d_detail {

namespace {

// G^T (3 x 4) of F(2, 3): rows (1, 1/2, 1/2, 0), (0, 1/2, -1/2, 0), (0, 1/2, 1/2, 1), on rows of 16
// channels: 4 rows at stride ms -> 3 at stride gs.
inline void weight_transform_t(const float* m, int ms, float* g, int gs) {
  for (int j = 0; j < 16; ++j) {
    const float h = 0.5f * (m[ms + j] + m[2 * ms + j]);
    g[j] = m[j] + h, g[gs + j] = 0.5f * (m[ms + j] - m[2 * ms + j]), g[2 * gs + j] = h + m[3 * ms + j];
  }
}

// g[27][16] = (G^T (x) G^T (x) G^T) m for the 64 rows of 16 channels at m + q * ms (q = (a * 4 + b) * 4 +
// c), 16 channels at a time.
void weight_grad_rows(const float* m, int ms, float* g) {
  float u[4][4][3][16], v[4][3][3][16];
  for (int a = 0; a < 4; ++a)
    for (int b = 0; b < 4; ++b) weight_transform_t(m + (a * 4 + b) * 4 * ms, ms, u[a][b][0], 16);
  for (int a = 0; a < 4; ++a)
    for (int k = 0; k < 3; ++k) weight_transform_t(u[a][0][k], 3 * 16, v[a][0][k], 3 * 16);
  for (int j = 0; j < 3; ++j)
    for (int k = 0; k < 3; ++k) weight_transform_t(v[0][j][k], 9 * 16, g + (j * 3 + k) * 16, 9 * 16);
}

// gw[c * 27 + k] += g[k * 16 + c] for c < n (<= 16), k < 27 (overwrite: gw = 0 + g, gw not read): taps
// 0 .. 23 of 8 channels at a time through 8 x 8 transposes (gw's rows written along them), the rest
// scalar. One tap at a time, 16 rows apart, the adds had taken a fifth of the sum at 256 -> 256 4^3
// N = 16 (1 thread, perf).
void add_taps(const float* g, int n, float* gw, bool overwrite) {
  const int n8 = n / 8 * 8;
  for (int k0 = 0; k0 + 8 <= 27; k0 += 8)
    for (int c0 = 0; c0 < n8; c0 += 8) {
      __m256 r[8];
      for (int k = 0; k < 8; ++k) r[k] = _mm256_loadu_ps(g + (k0 + k) * 16 + c0);
      transpose8x8(r);  // r[j]: taps k0 .. k0 + 7 of channel c0 + j
      for (int j = 0; j < 8; ++j) {
        float* row = gw + (c0 + j) * 27 + k0;
        _mm256_storeu_ps(row, _mm256_add_ps(overwrite ? _mm256_setzero_ps() : _mm256_loadu_ps(row), r[j]));
      }
    }
  for (int c = 0; c < n; ++c)
    for (int k = c < n8 ? 24 : 0; k < 27; ++k) gw[c * 27 + k] = (overwrite ? 0.f : gw[c * 27 + k]) + g[k * 16 + c];
}

// Up to kSharedTiles tiles the threads share each block (chunks = 1): 128 items per position (T = 128
// fp32, 256 bf16: 1 or 2 blocks, 2 barriers each), one dW~ stored once or twice. Measured with
// one dW~ for every shape (1 thread, CPU time, a throw-away driver, median of 5): 1.9-2.2x the
// chunked kernel at 256 -> 256 4^3 N = 16 (128 tiles; there 2 chunks of 16 MiB streamed once per block
// of 32), 1.15-1.4x at 128 -> 128 16^3 N = 4 and 8^3 N = 16, within 3 % at 32 and 64 channels; but
// on 2 threads of the loaded machine the 16 blocks' barriers at 128 -> 128 16^3 N = 4 took 1.6x the
// wall time of 4 chunks (a spinning waiter, a preempted worker), hence only for few blocks.
constexpr int64_t kSharedTiles = 256;

// Above: chunks of blocks of T tiles, the transforms of a block (64 x T x (Cin + Cout) floats, per
// thread) near 4 MiB, T within [32, 128] (1 thread, CPU time: T = 16 .. 128 within 5 % of each other at
// 32 -> 32 48^3 and 128 -> 128 16^3), and at most a quarter of the tiles (rounded up to 16): 4 blocks at least.
int tiles_per_block(int CB, int OB, int64_t tiles) {
  const int64_t quarter = (tiles + 63) / 64 * 16;
  return int(std::min<int64_t>(std::clamp(16384 / ((CB + OB) * 16) / 16 * 16, 32, 128), quarter));
}

// The chunks: one a thread, 2 at least (so 1 and 2 threads sum the same partials: the same bits), more
// threads only while their dW~ (64 * Cin * Cout floats each) stay within 16 MiB together; never more than
// the blocks. Until session 15 4 (2 a thread, scheduled dynamically: a preempted thread's second chunk
// went to the other); 2 read half the partials in the sum and, a thread's chunks now static,
// lost no balance: 2 threads under chrt, far state, a throw-away driver timing winograd_wgrad_bf16 (median
// of 29 calls), 4 / 2 chunks: 128 -> 128 8^3 N = 16 4.20 / 3.91 and 3.65 / 3.33 ms, 64 -> 64 16^3 N =
// 16 8.70 / 8.57 and 8.57 / 8.73; near state 128 -> 128 16^3 N = 16 27.4 / 26.6 and 27.1 / 26.9
// (docs/kernels.md "Session 15: Winograd backward-weights in the diffusion step").
int chunk_count(int64_t blocks, int64_t part_floats, int threads) {
  const int64_t budget = (int64_t(16) << 20) / 4;  // floats
  return int(std::min<int64_t>(blocks, std::max<int64_t>(2, std::min<int64_t>(threads, budget / part_floats))));
}

// The plan's extents and tiles (2^3 outputs each: ceil(extent / 2) per axis) for s.
WinoWgradPlan plan_tiles(const Conv3dShape& s) {
  WinoWgradPlan p;
  p.N = s.N, p.D = s.D, p.H = s.H, p.W = s.W, p.Cin = s.Cin, p.Cout = s.Cout;
  p.TD = (s.D + 1) / 2, p.TH = (s.H + 1) / 2, p.TW = (s.W + 1) / 2;
  return p;
}

}  // namespace

// The dispatch rule, measured against the direct kernel (genudc bench ops --threads 1 --clock cpu
// --split, Winograd forced off / on in one binary, loaded machine; docs/kernels.md "Session 9"): faster
// on every accepted shape up to 128 x 128 channels (1.2x at 64 -> 64 8^3 and 4^3 N = 8, 1.3x at 16 -> 16
// 32^3 N = 4, 1.6-2.1x at 32 .. 128 channels from 8^3 N = 4 up), 1.45x at 128 -> 256 8^3 N = 16, 1.15x
// at 192 -> 192 8^3 N = 4. At 256 -> 256 it was 1.0x while each of 2 chunks had its own dW~ (16 MiB),
// streamed once per block; with one dW~ (session 11, docs/kernels.md "Session 11") a throw-away driver
// calling winograd_wgrad(_bf16) and the dispatched conv3d_bwd_weights, median of 5, 1 thread, CPU
// time, direct / Winograd fp32 and bf16: 256 -> 256 4^3 N = 16 (128 tiles) 20.2 / 10.6 ms and 11.8 /
// 6.4, 8^3 N = 4 39.0 / 18.3 and 20.2 / 10.5, 8^3 N = 16 145 / 65 and 78 / 38. (Also 1.4-2x at 256 ->
// 512 and 512 -> 512, not taken: 32-64 MiB of dW~ and transforms for shapes of 16-128 tiles.)
// Session 15: up to 512 x 256 (dW~ 32 MiB, with the shared block's transforms 44 MiB bf16 / 56 MiB fp32, a
// workspace of those calls only): paper-64's diffusion decoder at 4^3 N = 16 (128 tiles), 512 -> 256 and
// 384 -> 256. A throw-away driver, 2 threads under chrt, far state, median of 19 calls, dispatched (direct)
// / winograd_wgrad(_bf16), 2 rounds: 512 -> 256 bf16 12.25 / 7.08 and 11.86 / 7.30 ms, fp32 20.11 / 10.10
// and 20.40 / 10.74; 384 -> 256 bf16 9.20 / 4.38 and 9.12 / 4.45, fp32 15.21 / 6.79 and 15.38 / 6.98.
constexpr int64_t kMaxChannelPairs = 512 * 256;

bool winograd_wgrad_accepts(const Conv3dShape& s) {
  return s.K == 3 && s.stride == 1 && s.pad == 1 && s.Cin >= 16 && s.Cout >= 16 && s.N > 0 && s.D > 0 &&
         s.H > 0 && s.W > 0;
}

// And at least 128 tiles (2^3 outputs each, over the batch). Before session 11 the bound was 256 tiles:
// the per-chunk dW~ (2 .. 4 of 64 Cin Cout floats, up to 16 MiB) outweighed the work saved below, and
// fp32 Winograd at 64 tiles (1.2x faster at 64 -> 64 8^3 and 4^3 N = 8) raised paper-64's diffusion
// batch-1 peak RSS by 25 MiB (928 -> 953 MiB against PyTorch's 1313: the <= 0.70 memory target of issue
// 13). One dW~ (session 11, the driver above, direct / Winograd ms fp32 and bf16): 128 -> 128 4^3 N =
// 16 (128 tiles) 4.97 / 2.20 and 3.22 / 1.29, 64 -> 64 8^3 N = 2 (128 tiles) 1.37 / 0.53 and 0.74 /
// 0.37; at 64 tiles 2x too (64 -> 64 4^3 N = 8: 0.75 / 0.42 and 0.49 / 0.26), left to the direct kernel:
// from 64 tiles paper-64's diffusion batch-1 peak RSS rose 927.4 / 927.7 -> 930.7 / 930.6 MiB (peak of live
// tensors 910.1 -> 913.1; genudc bench train --config paper-64 --measure diffusion --batch 1 --repeats 3
// --threads 2 --torch off, 2 rounds, session 11 h115).
// Session 10's bf16 measurements (the same rule), against both the direct bf16 backward-weights and
// the fp32 Winograd (genudc bench ops --threads 1 --clock cpu --precision bf16 --split, bwdw row, the bf16
// Winograd forced off / on in one binary, 2 rounds, best of each, loaded machine; docs/kernels.md
// "Session 10"): direct bf16 / bf16 Winograd 1.67x at 64 -> 64 32^3 and 128 -> 128 16^3 N = 4, 1.72x at
// 64 -> 64 16^3 N = 16, 1.35x at 128 -> 128 8^3 N = 16, 1.41x at 32 -> 32 64^3, 1.42x at 16 -> 16 32^3
// N = 4, 1.50x at 32 -> 32 8^3 N = 4 (256 tiles), and 1.18-1.45x faster than the fp32 Winograd there.
// Session 13: from 64 tiles too where dW~ is at most 2 MiB (128 x 64 channel pairs; paper-64's batch-1
// shapes at 64 tiles have 128 x 128 or more and stay on the direct kernel): the tiny-32 diffusion U-Net's
// 4^3 N = 8 level (64 -> 64, 32 -> 64; decoder 128 -> 64, 96 -> 64). genudc bench ops --threads 1 --clock
// cpu --split, old / new alternating, 2-3 rounds, loaded machine: bwdw 64 -> 64 4^3 N = 8 0.644-0.645 /
// 0.290-0.322 ms, 32 -> 64 0.348-0.356 / 0.168-0.173, 128 -> 64 1.24-1.28 / 0.56 (docs/kernels.md
// "Session 13: small k3 convs against PyTorch").
constexpr int64_t kMinTiles = 128;
constexpr int64_t kMinTilesFewPairs = 64;
constexpr int64_t kFewPairs = 128 * 64;

bool winograd_wgrad_preferred(const Conv3dShape& s) {
  const int64_t pairs = int64_t(s.Cin) * s.Cout;
  return winograd_wgrad_accepts(s) && pairs <= kMaxChannelPairs &&
         plan_tiles(s).ntiles() >= (pairs <= kFewPairs ? kMinTilesFewPairs : kMinTiles);
}

// bf16 from 64 tiles at any channel count up to kMaxChannelPairs (fp32 keeps 128 above kFewPairs: the
// peak RSS above). Session 15, 2 threads, wall time (a throw-away driver calling conv3d_bwd_weights_bf16 and
// winograd_wgrad_bf16 round robin, median of 9, SCHED_FIFO bursts; docs/kernels.md "Session 15: bf16
// dispatch at 2 threads"), direct bf16 / bf16 Winograd ms: 128 -> 128 8^3 (64 tiles, the paper-64 refiner's
// 8^3 level) 0.64-0.66 / 0.35-0.36 in the VM's near state, 0.92 / 0.87 far; 256 -> 128 8^3 1.28-1.37 /
// 0.69-0.81 near.
bool winograd_wgrad_bf16_preferred(const Conv3dShape& s) {
  return winograd_wgrad_accepts(s) && int64_t(s.Cin) * s.Cout <= kMaxChannelPairs &&
         plan_tiles(s).ntiles() >= kMinTilesFewPairs;
}

void winograd_wgrad_rows(const WinoWgradPlan& p, int t, int T, int* o0, int* o1) {
  const int panels = p.OB * 2;
  *o0 = panels * t / T * 8, *o1 = panels * (t + 1) / T * 8;
}

namespace {
// gw[o][.] += G^T (the sum over chunks, in chunk order, of dW~[.][o][.]): its 64 rows of dW~ (64 x
// chunks runs of CW floats) summed into m (64, CW), then G^T 16 input channels at a time. Read 16 floats
// of each of the 64 x chunks rows at a time (as many streams), the sum had been latency-bound: a third
// of the bf16 kernel at 256 -> 256 4^3 N = 16 (1 thread, perf; docs/kernels.md "Session 12: Winograd
// backward-weights without the x repack"). One chunk (the shared mode: the rows this thread's GEMMs just
// wrote) G^T reads dW~ in place, and two or more sum the first two in one pass: until session 18 m was a
// copy of chunk 0 first, the copy (memmove) more than the bf16 GEMMs at 64 -> 64 4^3 N = 8 (1 thread,
// perf). The same sums: the same bits.
void sum_row(const WinoWgradPlan& p, const Conv3dShape& s, int o, float* m, float* gw, bool overwrite) {
  const int CW = p.CB * 16;
  const float* rows = p.dw + int64_t(o) * CW;
  int ms = int(p.dq);
  if (p.chunks > 1) {
    for (int q = 0; q < kWinoP; ++q) {
      const float* first = rows + q * p.dq;
      float* mq = m + q * CW;
      for (int c = 0; c < CW; ++c) mq[c] = first[c] + first[p.dchunk + c];
      for (int ch = 2; ch < p.chunks; ++ch)
        for (int c = 0; c < CW; ++c) mq[c] += first[ch * p.dchunk + c];
    }
    rows = m, ms = CW;
  }
  for (int c0 = 0; c0 < s.Cin; c0 += 16) {
    float g[27 * 16];
    weight_grad_rows(rows + c0, ms, g);
    add_taps(g, std::min(16, s.Cin - c0), gw + (int64_t(o) * s.Cin + c0) * 27, overwrite);
  }
}

void run_winograd_wgrad(const Conv3dShape& s, const float* x, const float* gy, float* gw, int up, bool bf16,
                        bool overwrite) {
  WinoWgradPlan p = plan_tiles(s);
  p.x = x, p.gy = gy, p.up = up, p.CB = (s.Cin + 15) / 16, p.OB = (s.Cout + 15) / 16;
  const int CW = p.CB * 16, OW = p.OB * 16, threads = omp_get_max_threads();
  const int64_t tiles = p.ntiles();
  p.dq = int64_t(OW) * CW + 16, p.dchunk = kWinoP * p.dq;
  if (tiles <= kSharedTiles) {
    p.T = int(std::min<int64_t>(bf16 ? 256 : 128, (tiles + 15) / 16 * 16)), p.chunks = 1;
  } else {
    p.T = tiles_per_block(p.CB, p.OB, tiles);
    p.chunks = chunk_count((tiles + p.T - 1) / p.T, int64_t(kWinoP) * OW * CW, threads);
  }
  p.ldk = bf16 ? p.T / 2 : p.T;  // items per position and channel (T: a multiple of 16 tiles)
  p.xq = p.ldk * CW + 16, p.gq = p.ldk * OW + 16;
  // the slab: 4 x rows x (W + 2) x 16, rows = 2 (tile rows of a segment - 1) + 4, a segment spanning at most
  // ceil(T / TW) + 1 tile rows; then one transposed source row (up = 2)
  const int seg_rows = std::min<int>(p.TH, (p.T + p.TW - 1) / p.TW + 1);
  p.slab_floats = int64_t(4) * (2 * seg_rows + 2) * (s.W + 2) * 16 + (s.W / 2 + 1) * 16;
  const int shared = p.chunks == 1;  // the shared block's X~ and dY~ (per thread ones: thread_scratch)
  Workspace dw_ws(p.dchunk * p.chunks), xt_ws(kWinoP * p.xq * shared), gt_ws(kWinoP * p.gq * shared);
  p.dw = dw_ws.data, p.xt = xt_ws.data, p.gt = gt_ws.data;
  bf16 ? winograd_wgrad_dw_avx512bf16(p) : winograd_wgrad_dw_avx512(p);
  // gw[o][.] += sum_row(o), a thread the rows of dW~ it computed (chunks = 1) or its share of them
  const profiler::Region region("conv3d.winograd_wgrad_sum");
#pragma omp parallel firstprivate(region)
  {
    int o0 = 0, o1 = 0;
    winograd_wgrad_rows(p, omp_get_thread_num(), omp_get_num_threads(), &o0, &o1);
    float* m = thread_scratch(int64_t(kWinoP) * CW);
    for (int o = o0; o < std::min(o1, s.Cout); ++o) sum_row(p, s, o, m, gw, overwrite);
  }
}

}  // namespace

void winograd_wgrad(const Conv3dShape& s, const float* x, const float* gy, float* gw, int up, bool overwrite) {
  run_winograd_wgrad(s, x, gy, gw, up, false, overwrite);
}

bool winograd_wgrad_bf16(const Conv3dShape& s, const float* x, const float* gy, float* gw, int up, bool overwrite) {
  if (!has_avx512_bf16() || !winograd_wgrad_accepts(s) || (up == 2 && (s.D % 2 || s.H % 2 || s.W % 2))) return false;
  run_winograd_wgrad(s, x, gy, gw, up, true, overwrite);
  return true;
}

}  // namespace genudc::conv3d_detail
