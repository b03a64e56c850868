// conv3d dispatcher: repacks NCDHW into channel-blocked buffers, packs the weights once per call and
// runs the SIMD drivers (conv3d_simd.h; conv3d_direct.h for Cout <= 4) for the best ISA; shapes no
// fast kernel accepts go to the reference (conv3d_ref.cpp). Workspace comes from the caching
// allocator (Tensor::empty).
#include <omp.h>

#include <algorithm>
#include <cstring>
#include <stdexcept>

#include "conv3d.h"
#include "conv3d_direct.h"
#include "conv3d_pack.h"
#include "conv3d_pointwise.h"
#include "bf16.h"
#include "winograd.h"
#include "winograd_wgrad.h"
#include "tensor/cpu.h"
#include "tensor/profiler.h"

namespace genudc {

using namespace conv3d_detail;

namespace {

// The stride-2 forward reads x unpacked (GatherPlanT::src_channel): fp32 AVX-512, k3 p1, full input
// blocks, rows of 4 outputs (one short-row tile a row, gather_short_rows: every tile position inside
// the row), even extents (no tap past the grid's end), output blocks in pairs (no tap-pair tiles). The
// same bits. 1 thread, CPU time, 3 alternating rounds, forward, ms: conv3d_s2_128-128_8^3_n16
// 4.04-4.08 against 4.72-5.06 (4 rounds; the x pack gone, ~96 % of peak). Rows of 8 (the 8 x 2 tile)
// did not pay at 16^3: 64 -> 64 16^3 N = 16 forward 10.1-11.0 -> 10.9-11.3 ms (3 rounds), where a
// tile's 16 channel rows are 16 KiB apart, in one set of the 12-way L1 (4 KiB a way); at 12 x 12 x 16
// (9 KiB apart) 5.2-5.8 -> 5.0-5.3. Hence also channels under 4 KiB (docs/kernels.md, session 14).
bool fwd_reads_x_unpacked(bool avx512, const Conv3dShape& s, bool transposed, int up) {
  return avx512 && !transposed && up == 1 && s.K == 3 && s.stride == 2 && s.pad == 1 && s.Cin % 16 == 0 &&
         s.Cout % 32 == 0 && s.D % 2 == 0 && s.H % 2 == 0 && s.W % 2 == 0 && s.OW() == 4 &&
         int64_t(s.D) * s.H * s.W * sizeof(float) < 4096;
}

constexpr int64_t kOwnWeightsPositions = 512;  // run_gather: each thread packs its own weights from here

// The stride-2 gathers with one group of output blocks (gather: at most kGatherNoc blocks, passes of one
// plane) pack their source themselves (GatherPlanT::pack_src): each thread the planes its slabs read, a
// window of destination planes at a time into its thread_scratch, as large as kSrcWindowBytes of source
// planes allows, and only with windows of at least kMinSrcWindow destination planes (a window packs
// again the source plane it shares with the next: 1 in 2k + 1 of the forward's, about 2 in k / 2 + 2 of
// backward-data's). Instead of one packed grid in a workspace, written by both threads in its own region,
// then read back by the gather from memory (and in the far state across the L3s where the allocator's
// block last held the other thread's lines). 2 threads, SCHED_FIFO bursts, far state (315-330 ns), 16 ->
// 16 32^3 N = 4 (windows of 3 output planes; backward-data 32, a whole item), `rt_ab.sh`, fwd+bwd ms: 3.12-3.18
// -> 2.70-2.72; against PyTorch (bench/torch_compare.py --only conv3d_s2_, 3 rounds, 299-416 ns) 1.00,
// 1.08, 1.10x -> 1.08, 1.14, 1.21x. docs/kernels.md "Session 17: the stride-2 source packed per thread".
// The same bits (a copy). Not measured apart from the noise: 32 -> 32 64^3's backward-data (windows of 2
// planes: kept out).
constexpr int64_t kSrcWindowBytes = int64_t(512) << 10;
constexpr int kMinSrcWindow = 3;
int src_window(bool avx512, const Conv3dShape& s, bool transposed, int up, const BlockedGrid& g, int OB) {
  if (!avx512 || s.K != 3 || s.stride != 2 || up != 1 || OB > kGatherNoc) return 0;
  if (!transposed && s.OW() <= 8) return 0;  // one_tile_rows (conv3d_simd.h): passes over several planes
  const int DZ = transposed ? s.D : s.OD();
  const int64_t plane_bytes = int64_t(g.NB) * g.Y * g.X * g.CBW * sizeof(float);
  int window = 0;
  while (window < DZ && gather_window_planes(window + 1, s.K, s.stride, transposed) * plane_bytes <= kSrcWindowBytes)
    ++window;
  return window >= kMinSrcWindow ? window : 0;
}

// Forward (dst = y; up = 2: src is x before its nearest 2x upsampling, pack_grid), or backward-data
// (dst = gx, += unless overwrite).
void run_gather(const Conv3dShape& s, bool avx512, const float* src, bool transposed, const float* w,
                const float* bias, float* dst, bool overwrite = false, int up = 1) {
  const int VB = vector_floats(avx512);
  const int CBW = std::min(transposed ? s.Cout : s.Cin, VB);
  GatherPlan p;
  Workspace src_ws(0);
  const bool unpacked = fwd_reads_x_unpacked(avx512, s, transposed, up);
  plan_gather(s, transposed, VB, bias, dst, p);
  const SrcPlanes planes(s, src, transposed, CBW);
  const int window = unpacked ? 0 : src_window(avx512, s, transposed, up, planes.g, p.OB);
  if (window > 0) {  // a window of planes.g per thread
    p.src = planes.g, p.src.Z = gather_window_planes(window, s.K, s.stride, transposed);
    p.pack_src = pack_src_planes, p.pack_src_ctx = &planes, p.src_window = window;
  } else {  // unpacked: block() = VB channels, batch() = Cin channels (the rule takes Cin a multiple of VB)
    p.src = unpacked ? ncdhw_grid(src, s.N, s.Cin, s.D, s.H, s.W, VB) : pack_gather_src(s, src, transposed, CBW, src_ws, up);
  }
  if (unpacked) p.margin = 0, p.src_channel = int64_t(s.D) * s.H * s.W;
  if (overwrite) p.accumulate = false;  // every destination row is stored, zero where no tap reaches it
  // The weights: every thread of the gather packs its own copy in full into its thread_scratch (its
  // slabs read all of them) inside the gather's region. One shared copy in a workspace, packed half by
  // each thread, was read half from the other thread's cache and rewritten at every call against the
  // other's copies of its lines (in the far state both across the two L3s); per-thread copies in a
  // workspace (256 KiB apart, session 15) still paid part of that, the allocator handing the block to other
  // buffers between calls. 2 threads, far state (trip 310-400 ns), SCHED_FIFO bursts, fwd+bwd against
  // PyTorch (bench/torch_compare.py --only conv3d_s2_), main -> this: 128 -> 128 16^3 1.00 -> 1.15x (4.65 ->
  // 4.04 ms), 16 -> 16 32^3 N = 4 0.88 -> 0.97x, 64 -> 64 16^3 N = 16 1.08 -> 1.14x; near state (60-90 ns)
  // 128 -> 128 16^3 3.45-3.50 -> 3.51-3.64 ms (each thread packs all the weights: ~90 us a call there).
  // docs/kernels.md "Session 16: stride 2 in the far state". The same bits (a copy).
  // Only where the pass has kOwnWeightsPositions outputs or more (each packed weight used that many
  // times): on the paper-64 diffusion's 4^3 convs at batch 1 (64 outputs, 256 x 256 x 27 weights, 7 MiB
  // packed per thread) the doubled pack made the fp32 step 7-14 % slower in the near state (0.251-0.262 ->
  // 0.280-0.286 s, peak RSS +25 MiB; /work/s16/final.sh, 2 threads, chrt bursts, 78-116 ns).
  const int T = omp_get_max_threads();
  const int64_t outputs = transposed ? int64_t(s.N) * s.D * s.H * s.W : int64_t(s.N) * s.OD() * s.OH() * s.OW();
  const WeightPack pack{s, w, transposed, VB, CBW, p.OB, p.src.NB};
  Workspace w_ws(0);
  if (T > 1 && outputs >= kOwnWeightsPositions) {
    p.pack_w = pack_weights_serial, p.pack_ctx = &pack, p.w_floats = pack.floats();
  } else {
    w_ws = Workspace(pack.floats());
    pack_weights(s, w, transposed, VB, CBW, p.OB, p.src.NB, w_ws.data);
    p.w = w_ws.data;
  }
  Workspace row_ws(p.rowbuf_floats * T);
  p.rowbuf = row_ws.data;
  if (avx512)
    conv3d_gather_avx512(p);
  else
    conv3d_gather_avx2(p);
}

// Layers with at most kSmallOut output channels (stride 1, K = 3, AVX-512): their forward is the
// direct kernel's (conv3d_direct.h), their backward-weights SmallOutWgradPlan's (rows of at least 2 outputs).
bool small_out_accepts(Isa isa, const Conv3dShape& s) {
  return isa == Isa::avx512 && s.Cout <= kSmallOut && s.K == 3 && s.stride == 1;
}
// bf16: conv3d_small_out_avx512bf16.cpp (the same pack, tasks and parts; products of rounded pairs).
// overwrite: gw = 0 + the sum (the bits of adding onto zeros), else gw += the sum.
void small_out_wgrad(const Conv3dShape& s, const float* x, const float* gy, float* gw, int up, bool overwrite,
                     bool bf16 = false) {
  SmallOutWgradPlan p;
  Workspace x_ws(0);
  p.x = pack_grid(x, s.N, s.Cin, s.D, s.H, s.W, 16, s.pad, x_ws, up);
  p.gy = gy, p.Cin = s.Cin, p.Cout = s.Cout, p.OD = s.OD(), p.OH = s.OH(), p.OW = s.OW();
  const int64_t rows = int64_t(s.N) * p.OD * p.OH;
  p.chunks = int(std::min<int64_t>(rows, std::max(1, (16 + p.x.NB - 1) / p.x.NB)));
  Workspace part_ws(int64_t(p.x.NB) * p.chunks * 27 * s.Cout * 16);
  p.part = part_ws.data;
  Workspace pairs_ws(bf16 ? small_out_pairs_floats(p) * omp_get_max_threads() : 0);
  p.gy_pairs = reinterpret_cast<uint32_t*>(pairs_ws.data);
  if (bf16)
    conv3d_small_out_wgrad_avx512bf16(p);
  else
    conv3d_small_out_wgrad_avx512(p);
  // gw[o][ic][tap] (+)= sum over chunks (in order) of part[(ib, chunk)][tap][o][c], ic = ib * 16 + c
  constexpr int VB = 16;
  const int64_t part_task = 27 * s.Cout * VB;
  const profiler::Region region("conv3d.wgrad_sum");
#pragma omp parallel for schedule(static) firstprivate(region)
  for (int ib = 0; ib < p.x.NB; ++ib)
    for (int tap = 0; tap < 27; ++tap)
      for (int o = 0; o < s.Cout; ++o) {
        float sum[VB] = {};
        for (int ch = 0; ch < p.chunks; ++ch) {
          const float* pc = p.part + (int64_t(ib) * p.chunks + ch) * part_task + (tap * s.Cout + o) * VB;
          for (int c = 0; c < VB; ++c) sum[c] += pc[c];
        }
        for (int c = 0; c < VB && ib * VB + c < s.Cin; ++c) {
          float& g = gw[(int64_t(o) * s.Cin + ib * VB + c) * 27 + tap];
          g = (overwrite ? 0.f : g) + sum[c];
        }
      }
}

// Backward-weights reads x as it is (NCDHW, Conv3dWgradSimd::wgrad_ncdhw_x) instead of a packed copy: fp32
// AVX-512, k3 stride 2, x not upsampled. The same bits; 1 thread, CPU time, 3 alternating rounds, main ->
// unpacked, ms: conv3d_s2_64-64_16^3_n16 10.8-11.0 -> 8.7-9.1, _128-128_8^3_n16 4.8-5.0 -> 4.0, _64-64_32^3
// 4.7-4.8 -> 4.2, _128-128_16^3 2.34-2.38 -> 2.12-2.16, _16-16_32^3_n4 1.8-2.0 -> 1.54-1.56, _32-32_64^3
// 13.2-13.6 -> 8.9-9.4 (the pack gone, and the kernel's x rows, one 64-byte run per channel at 16-wide
// rows, stream better than the packed grid's). Stride 1 (not tried: its kw-fused tiles) keeps the pack.
bool reads_x_unpacked(bool avx512, const Conv3dShape& s, int up) {
  return avx512 && s.K == 3 && s.stride == 2 && up == 1;
}

// Backward-weights through the channel-blocked layout (every shape; up as run_gather).
void wgrad_blocked(bool avx512, const Conv3dShape& s, const float* x, const float* gy, float* gw, int up,
                   bool overwrite) {
  const int VB = vector_floats(avx512);
  WgradPlan p;
  Workspace x_ws(0), gy_ws(0);
  if (reads_x_unpacked(avx512, s, up)) {
    p.x = ncdhw_grid(x, s.N, s.Cin, s.D, s.H, s.W, VB), p.x_channels = s.Cin;
  } else {
    p.x = pack_grid(x, s.N, s.Cin, s.D, s.H, s.W, std::min(s.Cin, VB), gather_margins(s, false), x_ws, up);
  }
  p.gy = pack_grid(gy, s.N, s.Cout, s.OD(), s.OH(), s.OW(), VB, 0, gy_ws);
  wgrad_with_parts(s, VB, p, avx512 ? conv3d_wgrad_avx512 : conv3d_wgrad_avx2, gw, overwrite);
}

// Backward-weights of a k3 s1 p1 conv with fewer output channels than a vector and more input ones
// (the 16 -> 3 output layers): the blocked kernel puts the output channels in the vector lanes (13 of
// 16 idle at Cout = 3), so the roles swap. gw^T is the backward-weights of the conv t from gy (Cout
// channels, padded by 1) to x (Cin channels, in the lanes) with the taps flipped:
//   gw[o][c][k] = sum_q x[c][q] gy[o][q + 1 - k] = gw_t[c][o][26 - k]   (k = (kd, kh, kw), each 2 - k)
bool swaps_wgrad(const Conv3dShape& s, int VB) {
  return s.K == 3 && s.stride == 1 && s.pad == 1 && s.Cout < VB && s.Cin > s.Cout;
}
void wgrad_swapped(bool avx512, const Conv3dShape& s, const float* x, const float* gy, float* gw, int up,
                   bool overwrite) {
  const int VB = vector_floats(avx512), KK = 27;
  const Conv3dShape t{s.N, s.Cout, s.Cin, s.OD(), s.OH(), s.OW(), 3, 1, 1};  // gy -> x, same extents
  WgradPlan p;
  Workspace x_ws(0), gy_ws(0), gw_t(int64_t(s.Cin) * s.Cout * KK);
  p.x = pack_grid(gy, s.N, s.Cout, s.OD(), s.OH(), s.OW(), s.Cout, 1, x_ws);
  p.gy = pack_grid(x, s.N, s.Cin, s.D, s.H, s.W, VB, 0, gy_ws, up);
  std::fill(gw_t.data, gw_t.data + int64_t(s.Cin) * s.Cout * KK, 0.f);
  wgrad_with_parts(t, VB, p, avx512 ? conv3d_wgrad_avx512 : conv3d_wgrad_avx2, gw_t.data);
  for (int o = 0; o < s.Cout; ++o)
    for (int c = 0; c < s.Cin; ++c)
      for (int k = 0; k < KK; ++k) {
        float& g = gw[(int64_t(o) * s.Cin + c) * KK + k];
        g = (overwrite ? 0.f : g) + gw_t.data[(int64_t(c) * s.Cout + o) * KK + 26 - k];
      }
}

// gw = 0 before a backward-weights that adds into it (the overwrite entry points' kernels that do not store)
void zero_gw(const Conv3dShape& s, float* gw) {
  const int64_t n = int64_t(s.Cout) * s.Cin * s.K * s.K * s.K;
  const profiler::Region region("conv3d.zero_gw");
#pragma omp parallel for simd schedule(static) if (parallel: n > (1 << 18)) firstprivate(region)
  for (int64_t i = 0; i < n; ++i) gw[i] = 0.f;
}

}  // namespace

bool conv3d_fwd_simd(Isa isa, const Conv3dShape& s, const float* x, const float* w, const float* b, float* y) {
  if (!simd_accepts(s)) return false;
  if (is_pointwise(s))
    pointwise_fwd(isa, Precision::fp32, s, x, w, b, y);
  else if (isa == Isa::avx512 && direct_accepts(s))  // Cout <= 4: positions in the lanes (conv3d_direct.h)
    conv3d_direct_fwd_avx512(s, x, w, b, y);
  else
    run_gather(s, isa == Isa::avx512, x, false, w, b, y);
  return true;
}

bool conv3d_bwd_data_simd(Isa isa, const Conv3dShape& s, const float* gy, const float* w, float* gx,
                          bool overwrite) {
  if (!simd_accepts(s)) return false;
  if (is_pointwise(s))
    pointwise_bwd_data(isa, Precision::fp32, s, gy, w, gx, overwrite);
  else
    run_gather(s, isa == Isa::avx512, gy, true, w, nullptr, gx, overwrite);
  return true;
}

namespace {
void bwd_weights_simd(Isa isa, const Conv3dShape& s, const float* x, const float* gy, float* gw, float* gb, int up,
                      bool overwrite) {
  // The pointwise shape: with few channel pairs on NCDHW (conv3d_pointwise.h), else through the blocked
  // layout, unless its rows are short (the 4^3 latent grids): its GEMM (M = Cout, N = Cin, K = N * voxels)
  // spent most of its time packing panels; the blocked kernel took 0.4-0.7x the time at 8^3 .. 32^3, but
  // 1.1-1.6x at 4^3 (1 thread, CPU time).
  const bool avx512 = isa == Isa::avx512;
  const bool pointwise_simd = is_pointwise(s) && pointwise_wgrad_accepts(s), pointwise_gemms = is_pointwise(s) && s.W < 8;
  const bool winograd = !pointwise_simd && !pointwise_gemms && avx512 && winograd_wgrad_preferred(s);
  const bool small_out = !pointwise_simd && !pointwise_gemms && !winograd && small_out_accepts(isa, s) && s.OW() >= 2;
  if (overwrite && (pointwise_simd || pointwise_gemms)) zero_gw(s, gw);  // these add into gw
  if (pointwise_simd)
    pointwise_bwd_weights_simd(isa, s, x, gy, gw);
  else if (pointwise_gemms)
    pointwise_bwd_weights(isa, Precision::fp32, s, x, gy, gw);
  else if (winograd)  // winograd_wgrad.cpp: the measured rule
    winograd_wgrad(s, x, gy, gw, up, overwrite);
  else if (small_out)  // Cout <= 4: 2.3x the swapped kernel (16 -> 3 32^3 N = 4)
    small_out_wgrad(s, x, gy, gw, up, overwrite);
  else if (swaps_wgrad(s, vector_floats(avx512)))
    wgrad_swapped(avx512, s, x, gy, gw, up, overwrite);
  else
    wgrad_blocked(avx512, s, x, gy, gw, up, overwrite);
  if (gb) add_bias_grad(s, gy, gb);
}
// The upsampled entry points take what the fp32 SIMD kernels take, but not the pointwise shape
// (its forward is a GEMM on the tensor itself) nor odd extents; and under bf16 the shapes whose
// dispatch runs bf16 Winograd (forward, backward-weights), which reads the upsampling while packing too
// (session 15: the paper-64 bf16 refiner 1 step 0.5-2 % faster, median of 5 steps, peak RSS 1029 -> 1013 MiB;
// docs/kernels.md "Session 15: bf16 dispatch at 2 threads").
bool even_extents(const Conv3dShape& s) { return s.D % 2 == 0 && s.H % 2 == 0 && s.W % 2 == 0; }
bool upsampled_simd(const Conv3dShape& s, Precision prec) {
  return prec == Precision::fp32 && simd_accepts(s) && !is_pointwise(s) && even_extents(s);
}
bool upsampled_fwd_bf16(const Conv3dShape& s, Precision prec) {
  return prec == Precision::bf16 && even_extents(s) && winograd_bf16_takes(s);
}
bool upsampled_wgrad_bf16(const Conv3dShape& s, Precision prec) {
  return prec == Precision::bf16 && even_extents(s) && has_avx512_bf16() && winograd_wgrad_bf16_preferred(s);
}
}  // namespace

bool conv3d_bwd_weights_simd(Isa isa, const Conv3dShape& s, const float* x, const float* gy, float* gw, float* gb,
                             bool overwrite) {
  if (!simd_accepts(s)) return false;
  bwd_weights_simd(isa, s, x, gy, gw, gb, 1, overwrite);
  return true;
}

bool conv3d_fwd_upsampled(const Conv3dShape& s, const float* x, const float* w, const float* b, float* y,
                          Precision prec) {
  const bool bf16 = upsampled_fwd_bf16(s, prec);
  if (!bf16 && !upsampled_simd(s, prec)) return false;
  const SerialIfSmall serial(s.flops());
  const bool avx512 = best_isa() == Isa::avx512;
  if (bf16)  // as conv3d_fwd on the upsampled grid (the same bits)
    winograd_fwd_bf16(s, x, w, b, y, 2);
  else if (winograd_fwd_takes(s))
    winograd_fwd(best_isa(), s, x, w, b, y, 2);
  else if (avx512 && direct_accepts(s))
    conv3d_direct_fwd_avx512(s, x, w, b, y, 2);
  else
    run_gather(s, avx512, x, false, w, b, y, false, 2);
  return true;
}

bool conv3d_bwd_weights_upsampled(const Conv3dShape& s, const float* x, const float* gy, float* gw, float* gb,
                                  Precision prec, bool overwrite) {
  const bool bf16 = upsampled_wgrad_bf16(s, prec);
  if (!bf16 && !upsampled_simd(s, prec)) return false;
  const SerialIfSmall serial(s.flops());
  if (!bf16) {
    bwd_weights_simd(best_isa(), s, x, gy, gw, gb, 2, overwrite);
  } else {  // as conv3d_bwd_weights on the upsampled grid
    winograd_wgrad_bf16(s, x, gy, gw, 2, overwrite);
    if (gb) add_bias_grad(s, gy, gb);
  }
  return true;
}

// The ordered list: the bf16 kernel when asked for, the CPU has it and it is the faster one (bf16 GEMMs
// for the pointwise shape, Winograd in bf16 where winograd_bf16_takes, else the direct bf16 kernel),
// Winograd in fp32 for the forward and backward-data where winograd_fwd_takes / winograd_bwd_data_takes
// (winograd.h), the SIMD kernel
// for the best ISA if it accepts the shape, else the reference. Each public entry point runs small
// shapes on one thread (SerialIfSmall, tensor/cpu.h).
//
// Precision::bf16 keeps the fp32 kernel (mixed precision per op, as autocast) where that was faster
// (1 thread, CPU time, fp32 / bf16 through these entry points, tiny-32 / paper-64 shapes; docs/kernels.md
// "Session 10: bf16 dispatch on small shapes"):
// - pointwise forward and backward-data: the fp32 NCDHW product kernel from 32^3 (0.41-0.59x at 48 -> 16
//   32^3 N = 4, 0.47-0.74x at 96 -> 32 64^3), and the fp32 dispatch below 128 x 64 channel pairs
//   (0.80-0.91x at 96 -> 32 and 64 -> 32 8^3 N = 8, where bf16 packing weighs as much as the products;
//   session 12: 0.93-0.96x at 64 -> 64 4^3 N = 8, 0.78-0.81x at 32 -> 64). Session 12's bf16 driver (one
//   region a call, conv3d_pointwise_bf16.cpp) wins on the rest: forward / backward-data 1.5-1.8x /
//   1.4-1.8x at 8^3 N = 16, 1.5-1.7x / 1.4-1.5x at 4^3 N = 16 with 128 -> 256 .. 256 -> 768 (the fp32
//   product kernel's grids below 8^3 ran 0.16-0.52x against the bf16 GEMM per item), 1.11-1.25x /
//   1.00-1.04x at 128 -> 64 and 192 -> 64 16^3 N = 16 (0.74-0.87x / 0.88-1.03x as a GEMM per item),
//   1.04-1.28x at 64 -> 192 4^3 N = 8;
// - pointwise backward-weights: the fp32 one on those grids up to 2048 channel pairs (0.67x at 48 -> 16
//   32^3 N = 4, 0.73x at 32 -> 64 4^3 N = 8; 96 -> 32 64^3 stayed bf16 at 1.09x, 8^3 and 16^3 at 1.37-1.56x;
//   at 2 threads 96 -> 32 64^3 lost, below);
// - k3 forward with at most kDirectMaxCout outputs: the fp32 direct kernel (0.74x at 16 -> 3 32^3 N = 4,
//   0.77x at 32 -> 3 64^3, against the bf16 gather). Since session 16 the bf16 direct kernel there
//   (conv3d_direct.h), where fwd_precision keeps bf16 (rows over 8): 2 threads, SCHED_FIFO bursts, far state
//   (291-308 ns), `rt_ab.sh` fwd fp32 direct / bf16 direct ms: 32 -> 3 64^3 10.0 / 3.34-3.36, 16 -> 3 32^3 N = 4
//   1.95 / 0.90-1.00; and k3 backward-weights with fewer outputs than a vector and more inputs
//   (swaps_wgrad): the fp32 small-output or swapped kernel (0.32-0.34x at 16 -> 3 32^3 N = 4 and 32 -> 3
//   64^3, 0.65x at 32 -> 8 and 16 -> 8 8^3; since session 17 a bf16 small-output kernel at Cout <= 4 on
//   rows over 8, small_out_wgrad_in_bf16);
// - session 11 (1 thread, CPU time, genudc bench ops --split --precision bf16, fp32 / bf16 time): the k3
//   stride-1 forward with at most 8 outputs on rows of at most 8 (0.76-0.77x at 32 -> 8 8^3 N = 8, the
//   tiny-32 diffusion output; 64 -> 8 16^3 N = 16 stays bf16 at 1.12x) and the k3 stride-1 backward-data
//   with at most kDirectMaxCout sources into one vector of outputs (0.88-0.90x at 16 -> 3 32^3 N = 4;
//   32 -> 3 64^3 stays bf16 at 1.17-1.24x): the fp32 dispatch (Winograd fp32 at 32 -> 8 8^3), where the
//   direct bf16 kernel repacks and rounds its operands for few products.
namespace {
bool pointwise_bf16(Precision prec, const Conv3dShape& s) {
  return prec == Precision::bf16 && has_avx512_bf16() && is_pointwise(s) && simd_accepts(s);
}
// The precision the pointwise forward and backward-data run in under Precision::bf16 (the rule above).
// Session 17: the backward-data also fp32 on fewer than 8^3 columns in all (N * S; the paper-64 diffusion
// U-Net's 4^3 level at batch 1), where the bf16 driver's transpose and pairing of w (Cin x Cout) weighs as
// much as the products. 2 threads, SCHED_FIFO bursts, far (347-381 ns), `rt_ab.sh` bwdd fp32 / bf16 ms: 256 ->
// 768 4^3 (the attention's qkv) 0.125 / 0.142, 256 -> 256 0.040 / 0.052, 512 -> 256 0.077 / 0.092 (the step's
// profile, far: 287 us a qkv call in bf16); the forward stays bf16 there (0.111 / 0.097, 0.039 / 0.041,
// 0.075 / 0.066), as does the backward-data at 4^3 N = 16 (1.46-1.69x).
// Session 18: the forward too, once the fp32 product split its one column's output rows between the threads
// (conv3d_pointwise_simd.h run_columns): `BINS=new P=bf16 rt_ab.sh`, 2 threads, far (339-370 ns), fwd fp32 /
// bf16 ms, 2 rounds: 256 -> 768 4^3 0.060 / 0.087, 0.061 / 0.093; 512 -> 256 0.041 / 0.064 (both rounds); 256 ->
// 256 0.023 / 0.041 (both); bwd-data level (0.061 / 0.061, 0.042 / 0.042, 0.023 / 0.023).
Precision pointwise_product_precision(const Conv3dShape& s) {
  const int64_t S = int64_t(s.D) * s.H * s.W;
  const bool bf16 = S < 32 * 32 * 32 && int64_t(s.Cin) * s.Cout >= 128 * 64 && s.N * S >= 8 * 8 * 8;
  return bf16 ? Precision::bf16 : Precision::fp32;
}
// Session 15 (2 threads, wall time, genudc bench ops --threads 2 --repeats 5 --split --precision bf16 in
// SCHED_FIFO bursts, bwdw fp32 / bf16 ms; docs/kernels.md "Session 15: bf16 dispatch at 2 threads"): also the
// fp32 NCDHW kernel on grids of at least 32^3 up to kPointwiseWgradPairs, 96 -> 32 64^3 (the paper-64
// refiner's decoder skip) 10.9 / 19.3 near, 14.0-14.7 / 18.0-19.7 far (the step's profile: 9.5 / 17.8 ms a
// call); not above them (96 -> 64 32^3, 6144 pairs: 2.33 / 2.71 near, 2.61-2.75 / 2.61-2.68 far, the fp32
// blocked kernel) nor below 32^3 (64 -> 64 4^3 N = 8, 4096 pairs: 0.103 / 0.046).
// Session 17: also the fp32 blocked kernel on those grids up to 6144 pairs, where the bf16 driver packs each
// 32-channel panel of x twice (3 panels on 2 threads: each packed by 2 tasks of half its row tiles), so 96 ->
// 64 32^3 (the refiner's decoder skip) took as long as 128 -> 64. 2 threads, SCHED_FIFO bursts, far (342-389
// ns), `BINS=main P=bf16 rt_ab.sh`, bwdw fp32 / bf16 ms: 96 -> 64 32^3 2.81 / 3.47, 3.51 / 3.50; the step's
// profile (far, 331-381 ns, medians of 3 calls) 1.95 (pack_grid + wgrad) / 2.91. Not 128 -> 64 32^3 (8192
// pairs: 3.46, 3.54 / 2.74, 3.06) nor 192 -> 64 32^3 (12288: 4.96, 5.14 / 4.12, 4.12), where bf16 stays.
// Session 18: also the fp32 NCDHW kernel from 16^3 up to 1536 pairs, the tiny-32 refiner's and VAE's 16^3 skips
// at batch 4, where the bf16 GEMMs' packing weighs as much as their products. 2 threads, SCHED_FIFO bursts, far
// (358-373 ns), `rt_ab.sh` bwdw fp32 / bf16 ms, 2 rounds: 16 -> 32 0.191 / 0.473, 0.189 / 0.448; 48 -> 32 0.421
// / 0.497, 0.420 / 0.499; not 64 -> 32 16^3 N = 4 (2048 pairs: 0.689 / 0.527, 0.691 / 0.514) nor 64 -> 32 8^3
// N = 4 and 8 (0.133, 0.192 / 0.066, 0.063; 0.222, 0.494 / 0.123, 0.145), where bf16 stays.
bool pointwise_wgrad_in_bf16(const Conv3dShape& s) {
  const int64_t S = int64_t(s.D) * s.H * s.W, pairs = int64_t(s.Cin) * s.Cout;
  const bool fp32_product = pointwise_product_accepts(s) && (pairs <= 2048 || (S >= 32 * 32 * 32 && pairs <= 6144));
  return !fp32_product && !(S >= 16 * 16 * 16 && pairs <= 1536);
}
// Session 17: the small-output backward-weights in bf16 on rows over 8 (conv3d_small_out_avx512bf16.cpp). 2
// threads, SCHED_FIFO bursts (`BINS="main new" P=bf16 rt_ab.sh`), bwdw ms main (the fp32 kernel) / new: 32 -> 3
// 64^3 near (87 ns) 7.15 / 6.21, unprobed rounds 7.04, 7.21 / 6.51, 6.74; 16 -> 3 32^3 N = 4 near 1.49 / 1.22,
// unprobed 1.32, 1.33 / 1.24, 1.26 (docs/kernels.md "Session 17: the VAE's skip and output conv (h172)").
// Rows of at most 8 keep fp32 (not measured; the forward's rule).
bool small_out_wgrad_in_bf16(const Conv3dShape& s) {
  return has_avx512_bf16() && small_out_accepts(best_isa(), s) && s.OW() > 8;
}
// The session-11 rules above: fp32 (its whole dispatch, Winograd included) for those k3 passes.
// Session 18: also the tiny-32 stride-2 16 -> 16 32^3 N = 4 forward, where the fp32 gather reads x unpacked
// and the bf16 one packs it into channel pairs first. 2 threads, SCHED_FIFO bursts, far (341-377 ns),
// `BINS=main P=bf16 rt_ab.sh`, fwd fp32 / bf16 ms: 0.75 / 0.81, 0.77 / 0.88; in the VAE 4 bf16 step (profiles,
// medians of 5 calls) 1.04-1.19 (5 runs) -> 0.88-1.01 ms a call. Not the input conv 3 -> 16 32^3 N = 4 (1.59 /
// 2.14, 1.57 / 2.05 in the bursts), whose fp32 forward took the VAE step's stride-2 and input convs' backward
// 0.6 ms slower (docs/kernels.md "Session 18: tiny-32 outside Winograd (h184)").
Precision fwd_precision(Precision prec, const Conv3dShape& s) {
  const bool few_outputs = s.K == 3 && s.stride == 1 && !winograd_bf16_takes(s) && s.Cout <= 8 && s.OW() <= 8;
  const bool stride2_one_block = s.K == 3 && s.stride == 2 && s.Cin <= 16;
  return few_outputs || stride2_one_block ? Precision::fp32 : prec;
}
Precision bwd_data_precision(Precision prec, const Conv3dShape& s) {
  const bool fp32_faster =
      s.K == 3 && s.stride == 1 && !winograd_bf16_takes(s) && s.Cout <= kDirectMaxCout && s.Cin <= 16;
  return fp32_faster ? Precision::fp32 : prec;
}
}  // namespace
void conv3d_fwd(const Conv3dShape& s, const float* x, const float* w, const float* b, float* y, Precision prec) {
  const SerialIfSmall serial(s.flops());
  prec = fwd_precision(prec, s);
  if (pointwise_bf16(prec, s)) return pointwise_fwd(best_isa(), pointwise_product_precision(s), s, x, w, b, y);
  if (prec == Precision::bf16 && winograd_bf16_takes(s) && winograd_fwd_bf16(s, x, w, b, y)) return;
  if (prec == Precision::bf16 && direct_accepts(s) && has_avx512_bf16())
    return conv3d_direct_fwd_avx512bf16(s, x, w, b, y);
  if (prec == Precision::bf16 && !direct_accepts(s) && conv3d_fwd_bf16(s, x, w, b, y)) return;
  if (prec == Precision::fp32 && winograd_fwd_takes(s) && winograd_fwd(best_isa(), s, x, w, b, y)) return;
  if (!conv3d_fwd_simd(best_isa(), s, x, w, b, y)) conv3d_fwd_ref<float>(s, x, w, b, y);
}
bool conv3d_fwd_residual(const Conv3dShape& s, const float* x, const float* w, const float* b, const float* res,
                         float* y, Precision prec) {  // conv3d_fwd's order, up to its first non-Winograd kernel
  prec = fwd_precision(prec, s);
  if (pointwise_bf16(prec, s)) return false;
  const SerialIfSmall serial(s.flops());
  if (prec == Precision::bf16 && winograd_bf16_takes(s)) return winograd_fwd_bf16(s, x, w, b, y, 1, res);
  if (prec == Precision::fp32 && winograd_fwd_takes(s)) return winograd_fwd(best_isa(), s, x, w, b, y, 1, res);
  return false;
}
void conv3d_bwd_data(const Conv3dShape& s, const float* gy, const float* w, float* gx, Precision prec) {
  const SerialIfSmall serial(s.flops());
  prec = bwd_data_precision(prec, s);
  if (pointwise_bf16(prec, s)) return pointwise_bwd_data(best_isa(), pointwise_product_precision(s), s, gy, w, gx);
  if (prec == Precision::bf16 && winograd_bf16_takes(s) && winograd_bwd_data_bf16(s, gy, w, gx)) return;
  if (prec == Precision::bf16 && conv3d_bwd_data_bf16(s, gy, w, gx)) return;
  if (prec == Precision::fp32 && winograd_bwd_data_takes(s) && winograd_bwd_data(best_isa(), s, gy, w, gx)) return;
  if (!conv3d_bwd_data_simd(best_isa(), s, gy, w, gx)) conv3d_bwd_data_ref<float>(s, gy, w, gx);
}
bool conv3d_bwd_data_adds_last(const Conv3dShape& s, Precision) {  // conv3d_bwd_data's kernels
  // Every kernel conv3d_bwd_data runs but the reference, in either precision: the pointwise shapes' bf16 or
  // fp32 GEMM per item (beta 1) or fp32 NCDHW product, which adds the old gx to its finished sums (session 17:
  // the 64 -> 32 64^3 skip's gradient add, `autograd.accumulate` 1.9 ms a call on 2 threads, went; docs/kernels.md
  // "Session 17: the VAE's skip and output conv (h172)"); Winograd's stores; the gather kernels (fp32 and bf16,
  // conv3d_simd.h store_row), which sum every tap and source block of a row first (session 18: the refiner's
  // stride-2 backward-data, whose x already has the decoder skip's gradient: its `autograd.accumulate`, 0.95-1.0
  // ms a call at 32 -> 32 64^3, went).
  return simd_accepts(s);
}
void conv3d_bwd_data_overwrite(const Conv3dShape& s, const float* gy, const float* w, float* gx, Precision prec) {
  prec = bwd_data_precision(prec, s);
  // The bf16 pointwise product with beta 0: its accumulators start at +0 and are stored times alpha = 1, so
  // the bits of beta 1 onto zeros (before: the zeroing pass below, 0.6 / 2.2 ms a call at 128 / 192 -> 64
  // 16^3 N = 16 on 2 threads, docs/kernels.md "Session 14: time outside the kernels").
  if (pointwise_bf16(prec, s)) {
    const SerialIfSmall serial(s.flops());
    return pointwise_bwd_data(best_isa(), pointwise_product_precision(s), s, gy, w, gx, true);
  }
  if (prec == Precision::fp32) {
    const SerialIfSmall serial(s.flops());
    if (winograd_bwd_data_takes(s) && winograd_bwd_data(best_isa(), s, gy, w, gx, true)) return;
    if (conv3d_bwd_data_simd(best_isa(), s, gy, w, gx, true)) return;
  } else if (prec == Precision::bf16) {  // conv3d_bwd_data's order; the gather stores (before: zeroed first)
    const SerialIfSmall serial(s.flops());
    if (winograd_bf16_takes(s) && winograd_bwd_data_bf16(s, gy, w, gx, true)) return;
    if (conv3d_bwd_data_bf16(s, gy, w, gx, true)) return;
  }
  const int64_t n = int64_t(s.N) * s.Cin * s.D * s.H * s.W;
  const profiler::Region region("conv3d.zero_gx");
#pragma omp parallel for simd schedule(static) if (parallel: n > (1 << 18)) firstprivate(region)
  for (int64_t i = 0; i < n; ++i) gx[i] = 0.f;
  conv3d_bwd_data(s, gy, w, gx, prec);
}
void conv3d_bwd_weights(const Conv3dShape& s, const float* x, const float* gy, float* gw, float* gb,
                        Precision prec, bool overwrite) {
  const SerialIfSmall serial(s.flops());
  if (pointwise_bf16(prec, s) && pointwise_wgrad_in_bf16(s)) {
    if (overwrite) zero_gw(s, gw);  // the bf16 GEMMs add into gw
    pointwise_bwd_weights(best_isa(), prec, s, x, gy, gw);
    if (gb) add_bias_grad(s, gy, gb);  // fp32: a sum, no products
    return;
  }
  if (prec == Precision::bf16 && winograd_wgrad_bf16_preferred(s) && winograd_wgrad_bf16(s, x, gy, gw, 1, overwrite)) {
    if (gb) add_bias_grad(s, gy, gb);  // winograd_wgrad.cpp: the measured rule; gb fp32 (a sum)
    return;
  }
  if (prec == Precision::bf16 && small_out_wgrad_in_bf16(s)) {
    small_out_wgrad(s, x, gy, gw, 1, overwrite, true);
    if (gb) add_bias_grad(s, gy, gb);
    return;
  }
  // Stride 2 stays fp32 under bf16: the bf16 kernel packs x paired along rows into a grid the fp32 one never
  // builds (it reads x unpacked). bf16 / fp32 bwd-weights ms, 2 threads, far state (core round trip 319-351 ns),
  // `genudc bench ops --threads 2 --repeats 5 --split --precision bf16 --only conv3d_s2_...`, 2 rounds:
  // 32 -> 32 64^3 8.08 / 4.84, 7.82 / 4.90; 64 -> 64 32^3 2.99 / 2.46, 2.92 / 2.42; 16 -> 16 32^3 N4 1.95 / 0.92,
  // 2.00 / 0.90; 64 -> 64 16^3 N16 6.08 / 5.09; 128 -> 128 8^3 N16 2.86 / 2.18; 128 -> 128 16^3 1.20 / 1.18,
  // 1.15 / 1.17 (docs/kernels.md "Session 17: the paired bf16 packs (h177)").
  if (prec == Precision::bf16 && s.stride == 1 && !swaps_wgrad(s, 16) &&
      conv3d_bwd_weights_bf16(s, x, gy, gw, gb, overwrite))
    return;
  if (conv3d_bwd_weights_simd(best_isa(), s, x, gy, gw, gb, overwrite)) return;
  if (overwrite) zero_gw(s, gw);
  conv3d_bwd_weights_ref<float>(s, x, gy, gw, gb);
}

// Session 18: the pointwise backward-data and backward-weights in one pass over gy where the fp32 NCDHW
// product runs the backward-data in either precision (grids of at least 32^3: pointwise_product_precision) and
// the backward-weights is fp32 (not pointwise_wgrad_in_bf16), up to kPointwiseFusedPairs: the one pass takes
// the NCDHW backward-weights past kPointwiseWgradPairs too (there the blocked kernel ran, other bits). 2
// threads, SCHED_FIFO bursts, far (327-366 ns), `BINS="main new" P=bf16 rt_ab.sh`, fwdbwd (forward, one pass
// or the two backward kernels) ms main / new, fp32 and bf16 columns, 2 rounds:
//   96 -> 32 64^3 (the refiner's decoder skip)   bf16 25.8, 25.0 / 23.5, 23.4   (forward ~9.1 of it)
//   64 -> 32 64^3 (refiner, VAE skips)           bf16 17.5, 17.3 / 15.5, 16.0   (forward ~5.5)
//   96 -> 64 32^3 (refiner; 6144 pairs)          fp32 5.06, 5.00 / 4.50, 4.19   bf16 5.05, 5.06 / 4.28, 4.18
//   128 -> 64 32^3 (VAE, refiner; 8192)          fp32 6.91, 6.81 / 6.57, 6.40   (bf16: the bf16 GEMMs, unmoved)
//   192 -> 64 32^3 (refiner; 12288)              fp32 10.55, 9.81 / 9.59, 9.72  (bf16 unmoved)
//   32 -> 64 32^3                                fp32 1.77, 1.74 / 1.68, 1.69
//   48 -> 16 32^3 N = 4 (tiny-32)                fp32 4.14, 3.91 / 3.47, 3.50   bf16 4.04, 3.89 / 3.42, 3.45
bool conv3d_bwd_pointwise_takes(const Conv3dShape& s, Precision prec) {
  const bool fp32_kernels = prec == Precision::fp32 || !pointwise_bf16(prec, s) ||
                            (pointwise_product_precision(s) == Precision::fp32 && !pointwise_wgrad_in_bf16(s));
  return is_pointwise(s) && simd_accepts(s) &&
         int64_t(s.D) * s.H * s.W >= kPointwiseLongGrid && int64_t(s.Cin) * s.Cout <= kPointwiseFusedPairs && fp32_kernels;
}
void conv3d_bwd_pointwise(const Conv3dShape& s, const float* x, const float* gy, const float* w, float* gx,
                          bool overwrite_gx, float* gw, float* gb, Precision prec) {
  if (!conv3d_bwd_pointwise_takes(s, prec)) throw std::logic_error("conv3d_bwd_pointwise: not its shape");
  const SerialIfSmall serial(2 * s.flops());
  zero_gw(s, gw);  // the product adds into gw
  pointwise_bwd_simd(best_isa(), s, x, gy, w, gx, overwrite_gx, gw);
  if (gb) add_bias_grad(s, gy, gb);
}

}  // namespace genudc
