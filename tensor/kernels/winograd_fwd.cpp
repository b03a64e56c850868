// Winograd F(2x2x2, 3x3x3) dispatcher (winograd.h), fp32 and bf16: describes the source's channel-blocked
// grid with zero margins (the driver packs it plane by plane), transforms the weights once per call (bf16:
// then rounds them to pairs), sizes the blocks for L2 and runs the driver of the ISA (winograd_simd.h).
#include <omp.h>

#include <algorithm>

#include "bf16.h"
#include "conv3d_pack.h"
#include "winograd.h"

namespace genudc {

using namespace winograd_detail;
using conv3d_detail::Bf16Pair;
using conv3d_detail::Workspace;

namespace {

bool winograd_shape(const Conv3dShape& s) {
  return s.N > 0 && s.Cin > 0 && s.Cout > 0 && s.D > 0 && s.H > 0 && s.W > 0 && s.K == 3 && s.stride == 1 &&
         s.pad == 1;
}

// Once per call, the weight transform weighs against the GEMMs as 1 / tiles. Where positions are a
// multiple of 4 KiB apart, the 64 stores of each transform land in one L1 set; a cache line between
// positions makes it 2x faster, but the GEMMs reading U slower. Measured (1 thread, CPU time, median
// of 15, AVX-512, line / none): faster at <= 128 tiles, 64 -> 64 4^3 N = 8 forward 0.33 / 0.41 ms,
// 32 -> 64 4^3 N = 8 0.18 / 0.21, 64 -> 64 8^3 0.34 / 0.39, 256 -> 256 4^3 N = 16 10.4 / 12.0; slower
// above: 32 -> 32 8^3 N = 4, 8 (256, 512 tiles) 3-5 %, 128 -> 128 8^3 N = 16 (1024) 7 %. (Measured with
// the transform of session 13; since session 14 it groups items where positions alias,
// winograd_weights_simd.h, and costs 2-4x less.)
constexpr int64_t kFewTiles = 128;
// bf16 (session 11): the same cache line between positions of U2 (pairs; before, none) up to 512 tiles,
// where its GEMMs are faster and the transform weighs more. Measured (1 thread, CPU time, median of 7,
// genudc bench ops --split --precision bf16, none / line, two rounds): 64 -> 64 4^3 N = 8 (64 tiles)
// forward 0.252-0.256 / 0.248-0.254 ms, 32 -> 32 8^3 N = 8 (512) 0.397-0.404 / 0.385-0.388, 32 -> 64
// 4^3 N = 8 0.159 / 0.150; backward-data the same or 1-3 % faster. Same bits (a layout only).
constexpr int64_t kFewTilesBf16 = 512;

// Session 14: U of kStreamU bytes and more (256 -> 256: 16 MiB fp32, 8 MiB bf16) is stored
// non-temporally where its positions are not a multiple of 4 KiB apart: it passes L2 whatever the
// stores, the GEMMs stream it from memory anyway (kBigU), and the stores skip the read for ownership.
// With positions a multiple of 4 KiB apart the non-temporal stores ran slower than plain ones (each
// item's 64 lines in one DRAM bank). Measured: docs/kernels.md "Session 14: Winograd weight transforms".
constexpr int64_t kStreamU = int64_t(8) << 20;

// u (transform_weights) or u2 (bf16 pairs) of the call, by the ISA's transform (winograd_weights_simd.h).
// The pairs are rounded straight from the two rows' transforms: before session 11, u was written in fp32
// (4 MiB at 128 -> 128) and paired in a second pass: perf samples of the 128 -> 128 16^3 N = 4 bf16
// forward (1 thread) in the weight transform and pairing, 6.2 % -> 2.4 %.
template <class T>
void transform_weights(Isa isa, const Conv3dShape& s, const float* w, bool transposed, int CinP, int CoutP,
                       int64_t pos_stride, T* u) {
  WeightsJob j;
  j.w = w, j.transposed = transposed;
  j.Ci = transposed ? s.Cout : s.Cin, j.Co = transposed ? s.Cin : s.Cout;
  j.CinP = CinP, j.CoutP = CoutP, j.pos_stride = pos_stride;
  j.stream = kPositions * pos_stride * 4 >= kStreamU && pos_stride % 1024 != 0;
  if constexpr (kChannelsPerItem<T> == 2)
    winograd_weight_pairs_avx512bf16(j, u);
  else if (isa == Isa::avx512)
    winograd_weights_avx512(j, u);
  else
    winograd_weights_avx2(j, u);
}

// Scratch per thread (V and M of a block) held to about half of a 1 MiB L2; at least one register
// tile of tiles, at most kMaxTiles. Output channels per pass over the 64 GEMMs (M's width): 32.
// Measured (1 thread, CPU time, median of 7, loaded machine), T x CC: 128 -> 128 16^3 N = 4: 12 x 32
// 36 ms, 12 x 64 41 ms, 24 x 32 38 ms, 48 x 32 51 ms; 64 -> 64 16^3: 12 x 32 2.6 ms, 12 x 64 2.9 ms;
// 32 -> 32 32^3: 9.4 .. 10.3 ms for every choice. This rule gives 12 x 32, 12 x 32 and 24 x 32 there.
constexpr int64_t kScratchBytes = 512 * 1024;
constexpr int kMaxTiles = 48;
constexpr int kPassChannels = 32;
constexpr int kBlocksPerThread = 4;

// Non-temporal output stores (=, forward and overwriting backward-data) from an output of 8 MiB: the
// lines are written whole, so the store skips the read for ownership (and the next op reads y from
// memory, not L3: the tiny-32 steps measured level, docs/kernels.md "Session 13: Winograd output
// stores"). Measured (session 13, 1 thread, CPU time, genudc bench ops --split --precision bf16,
// forward, 2 runs of 2 alternating rounds, normal / streamed, ms): 32 -> 32 64^3 fp32 34.4-36.1 /
// 31.4-32.9; 64 -> 64 16^3 N = 16 fp32 27.0-27.2 / 26.4-26.9, bf16 17.0-17.3 / 16.0-16.3; 64 -> 64 32^3
// bf16 7.96-8.17 / 7.66-7.78; 16 -> 16 32^3 N = 4 fp32 6.34-6.64 / 6.15-6.28; 128 -> 128 16^3 N = 4 level.
// A driver calling conv3d_fwd (min of 9) saw 1-3 %: 64 -> 64 16^3 N = 16 bf16 17.40-17.76 / 16.99-17.32,
// 128 -> 128 16^3 N = 4 bf16 14.87-15.37 / 14.48-15.21; the overwriting backward-data level to -1.5 %.
constexpr int64_t kStreamBytes = int64_t(8) << 20;

// Session 13 (fp32): where U passes kBigU (more than 32768 channel pairs, 256 -> 256: 16 MiB) every
// block streams all of it from memory for its T tiles, 12 at 256 -> 256 4^3 N = 16 (128 tiles, 11 blocks:
// 176 MiB a call), hence one block per thread there, at most kBigUTiles (V 4.7 MiB a thread at 256
// channels). 1 thread, CPU time, loaded machine, old / new alternating, 3 rounds: forward 9.8-13.8 /
// 9.7-10.7 ms, backward-data 11.7-12.8 / 9.1-10.3 (the old one slows as others take memory bandwidth;
// docs/kernels.md "Session 13: small k3 convs against PyTorch").
constexpr int64_t kBigU = int64_t(8) << 20;
constexpr int kBigUTiles = 72;

// Session 13: with few blocks per thread the last round of blocks leaves threads idle (256 tiles in
// 11 blocks of 24 on 2 threads: 6 blocks, 144 tiles, on one of them): the largest smaller T (a multiple of
// kRowTile) whose busiest thread gets at least 5 % fewer tiles (on 1 thread every T computes the same rows).
// On 2 threads it moves, fwd and bwd-data, fp32 32 -> 32 8^3 N = 4 (T 24 -> 12) and 32 -> 8 8^3 N = 8 (36 -> 24),
// bf16 32 -> 32 8^3 N = 4 (36 -> 12) and N = 8 (36 -> 24) of the bench cases. On 1 thread
// (CPU time, median of 9, 3 alternating rounds, T forced) those T run alike: 32 -> 32 8^3 N = 4 fwd
// 0.303-0.313 / 0.297-0.307 ms (24 / 12), 32 -> 8 8^3 N = 8 fwd 0.339-0.373 / 0.329-0.335 (36 / 24).
int evened(int64_t tiles, int64_t threads, int T) {
  if (threads == 1) return T;
  const auto busiest = [&](int64_t t) { return ((tiles + t - 1) / t + threads - 1) / threads * t; };
  int best = T;
  for (int t = T - kRowTile; t > 0; t -= kRowTile)
    if (busiest(t) * 20 < busiest(best) * 19) best = t;
  return best;
}

// T: the scratch rule above, and small enough for kBlocksPerThread blocks per thread on small grids, evened;
// the kBigU rule (each tile's sums run in the same order whatever its block: T changes no bits).
template <class T>
int tiles_per_block(const WinogradPlanT<T>& p) {
  const int64_t threads = omp_get_max_threads();
  if (kChannelsPerItem<T> == 1 && int64_t(kPositions) * p.upos * 4 > kBigU) {
    const int64_t per_thread = (p.tiles() + threads - 1) / threads;
    return int(std::min<int64_t>(kBigUTiles / kRowTile, (per_thread + kRowTile - 1) / kRowTile)) * kRowTile;
  }
  const int64_t tile_bytes = int64_t(kPositions) * (p.KP() + p.CC) * 4;
  const int64_t fit = std::clamp<int64_t>(kScratchBytes / tile_bytes / kRowTile, 1, kMaxTiles / kRowTile);
  const int64_t blocks = kBlocksPerThread * threads;
  const int64_t balanced = ((p.tiles() + blocks - 1) / blocks + kRowTile - 1) / kRowTile;
  return evened(p.tiles(), threads, int(std::max<int64_t>(1, std::min(fit, balanced))) * kRowTile);
}

// dst (N, Co, D, H, W) (+)= the k3 s1 p1 conv of src (N, Ci, D, H, W) (up = 2: of its 2x upsampling),
// with items T (float, or Bf16Pair: AVX-512 only).
template <class T>
void run(Isa isa, const Conv3dShape& s, const float* src, bool transposed, const float* w, const float* bias,
         float* dst, bool accumulate, int up, const float* residual = nullptr) {
  constexpr bool kBf16 = kChannelsPerItem<T> == 2;
  const bool avx512 = kBf16 || isa == Isa::avx512;
  const int VB = conv3d_detail::vector_floats(avx512);
  const int Ci = transposed ? s.Cout : s.Cin, Co = transposed ? s.Cin : s.Cout;
  WinogradPlanT<T> p;
  // margins: 1 (the padding), 2 where an odd extent's last tile reads one cell past the padded grid
  const int margin = (s.D % 2) | (s.H % 2) | (s.W % 2) ? 2 : 1;
  p.src.N = s.N, p.src.NB = (Ci + VB - 1) / VB, p.src.CBW = VB;  // pack_grid's geometry: packed by the driver
  p.src.Z = s.D + 2 * margin, p.src.Y = s.H + 2 * margin, p.src.X = s.W + 2 * margin;
  p.x = src, p.Ci = Ci, p.D = s.D, p.H = s.H, p.W = s.W, p.up = up, p.margin = margin;
  p.slot = p.src.NB * p.src.plane();
  p.off = margin - 1;
  p.CinP = p.src.NB * VB, p.CoutP = (Co + VB - 1) / VB * VB;
  p.TD = (s.D + 1) / 2, p.TH = (s.H + 1) / 2, p.TW = (s.W + 1) / 2;
  Workspace u_ws(0);
  if constexpr (kBf16) {
    p.upos = int64_t(p.KP()) * p.CoutP + (p.tiles() <= kFewTilesBf16 ? 16 : 0);  // transform_weights_pairs
    u_ws = Workspace(kPositions * p.upos);
    transform_weights(isa, s, w, transposed, p.CinP, p.CoutP, p.upos, reinterpret_cast<Bf16Pair*>(u_ws.data));
    p.u = reinterpret_cast<const Bf16Pair*>(u_ws.data);
  } else {
    p.upos = int64_t(p.CinP) * p.CoutP + (p.tiles() <= kFewTiles ? 16 : 0);  // transform_weights
    u_ws = Workspace(kPositions * p.upos);
    transform_weights(isa, s, w, transposed, p.CinP, p.CoutP, p.upos, u_ws.data);
    p.u = u_ws.data;
  }
  p.CC = std::min(p.CoutP, kPassChannels);
  p.Oc = Co, p.OD = s.D, p.OH = s.H, p.OW = s.W;
  p.T = tiles_per_block(p);
  p.dst = dst, p.bias = bias, p.accumulate = accumulate, p.residual = residual;
  p.stream = !accumulate && int64_t(s.N) * Co * s.D * s.H * s.W * 4 >= kStreamBytes;
  p.vtile = int64_t(kPositions) * p.KP() + 16, p.mtile = int64_t(kPositions) * p.CC + 16;
  if constexpr (kBf16)
    winograd_avx512bf16(p);
  else if (avx512)
    winograd_avx512(p);
  else
    winograd_avx2(p);
}

}  // namespace

bool winograd_fwd(Isa isa, const Conv3dShape& s, const float* x, const float* w, const float* b, float* y, int up,
                  const float* res) {
  if (!winograd_shape(s) || (up == 2 && (s.D % 2 || s.H % 2 || s.W % 2))) return false;
  run<float>(isa, s, x, false, w, b, y, false, up, res);
  return true;
}

bool winograd_bwd_data(Isa isa, const Conv3dShape& s, const float* gy, const float* w, float* gx, bool overwrite) {
  if (!winograd_shape(s)) return false;
  run<float>(isa, s, gy, true, w, nullptr, gx, !overwrite, 1);
  return true;
}

bool winograd_fwd_bf16(const Conv3dShape& s, const float* x, const float* w, const float* b, float* y, int up,
                       const float* res) {
  if (!has_avx512_bf16() || !winograd_shape(s) || (up == 2 && (s.D % 2 || s.H % 2 || s.W % 2))) return false;
  run<Bf16Pair>(Isa::avx512, s, x, false, w, b, y, false, up, res);
  return true;
}

bool winograd_bwd_data_bf16(const Conv3dShape& s, const float* gy, const float* w, float* gx, bool overwrite) {
  if (!has_avx512_bf16() || !winograd_shape(s)) return false;
  run<Bf16Pair>(Isa::avx512, s, gy, true, w, nullptr, gx, !overwrite, 1);
  return true;
}

// Winograd / direct kernel time (1 thread, CPU time, median of 5, AVX-512, loaded machine; tools in
// docs/kernels.md "Session 9"), forward and backward-data:
//   128 -> 128 16^3 N = 4   0.44 / 0.45      64 -> 64 32^3        0.63 / 0.60
//   64 -> 64 16^3           0.52 / 0.60      64 -> 64 8^3         0.70 / 1.05
//   64 -> 64 4^3 N = 8      0.47 / 0.69      32 -> 32 16^3 N = 4  0.66 / 0.66
//   32 -> 32 8^3 N = 8      0.72 / 0.66      32 -> 32 64^3        0.94 / 0.88
//   16 -> 32 16^3 N = 4     0.76 / 0.84      32 -> 16 32^3 N = 4  0.73 / 1.04
//   16 -> 16 32^3 N = 4     1.08 / 1.12
// and on small grids, where the weight transform (once per call) weighs: 64 -> 64 4^3 N = 1, 2, 4:
// 1.43 / 0.88, 0.97 / 1.05, 0.80 / 0.78; 128 -> 128 4^3: 1.18 / 1.09; 32 -> 32 4^3: 1.14 / 1.22,
// N = 8: 0.62 / 0.61; 32 -> 32 8^3: 0.76 / 0.77.
// Taken: at least 16 channels on either side and 512 channel pairs (16 -> 16 loses: with one vector of
// output channels the GEMM tiles issue a broadcast per multiply-add, and the transforms weigh as
// much as the products), and at least 256 positions over the batch (32 tiles).
// Session 11 (cheaper transforms and stores, docs/kernels.md): 16 -> 16 32^3 N = 4, direct -> Winograd,
// forward 9.4-9.6 -> 6.0-6.1 ms, backward-data 9.4-9.5 -> 6.1-6.6 ms (1 thread, CPU time, median of 5,
// 2 alternating rounds, loaded machine), so 16 x 16 channels are taken too from that size (131072
// positions over the batch; smaller 16 -> 16 grids not measured, left on the direct kernel).
bool winograd_takes(const Conv3dShape& s) {
  const int64_t positions = int64_t(s.N) * s.D * s.H * s.W;
  return winograd_shape(s) && s.Cin >= 16 && s.Cout >= 16 && positions >= 256 &&
         (s.Cin * s.Cout >= 512 || positions >= 131072);
}

// The forward with fewer output channels than a vector: Winograd's GEMMs fill half of each vector at
// Cout = 8, yet 32 -> 8 8^3 N = 8 (bench/op_shapes.h) took 0.41 ms against the gather
// kernel's 0.66 (1 thread, CPU time, median of 9, AVX-512). Its backward-data (8 -> 32) stayed on
// the gather kernel (0.344 ms against Winograd's 0.37-0.38) until session 13's GEMMs with V's stride
// a constant (winograd_simd.h): Winograd / gather backward-data 32 -> 8 8^3 N = 8 0.291-0.294 / 0.333-0.335
// ms, 64 -> 8 16^3 N = 16 (the paper-64 diffusion output) 9.5-10.1 / 11.4-12.4 ms (1 thread, CPU time,
// median of 9 and 5, 3 alternating rounds, loaded machine).
bool winograd_fwd_takes(const Conv3dShape& s) {
  return winograd_takes(s) ||
         (winograd_shape(s) && s.Cin >= 32 && s.Cout >= 8 && int64_t(s.N) * s.D * s.H * s.W >= 256);
}
bool winograd_bwd_data_takes(const Conv3dShape& s) { return winograd_fwd_takes(s); }

// bf16 Winograd / fp32 Winograd and bf16 Winograd / direct bf16 kernel time (1 thread, CPU time,
// median of 7, the three run alternately, AVX-512 + AVX512-BF16, loaded machine), forward | backward-data:
//   128 -> 128 16^3 N = 4   0.63 0.55 | 0.64 0.53     64 -> 64 32^3          0.77 0.80 | 0.78 0.84
//   128 -> 128 8^3 N = 16   0.63 0.54 | 0.64 0.56     64 -> 64 16^3 N = 16   0.71 0.67 | 0.75 0.66
//   64 -> 64 48^3           0.71 0.70 | 0.72 0.68     48 -> 48 32^3          0.77 0.84 | 0.78 0.90
//   64 -> 64 16^3           0.70 0.63 | 0.70 0.60     64 -> 64 8^3           0.83 0.94 | 0.87 0.97
//   64 -> 64 4^3 N = 8      0.85 0.97 | 0.84 0.89     64 -> 64 4^3 N = 4     0.94 1.13 | 0.97 1.11
//   32 -> 32 16^3 N = 4     0.76 0.83 | 0.76 0.78     32 -> 32 8^3 N = 8     0.77 0.78 | 0.74 0.79
//   32 -> 32 32^3           0.80 1.07 | 0.82 1.16     32 -> 32 48^3          0.77 0.91 | 0.77 0.89
//   32 -> 32 64^3           0.84 1.15 | 0.81 1.20     32 -> 64 32^3 N = 2    0.79 1.00 | 0.80 1.00
//   16 -> 32 16^3 N = 4     0.82 1.02 | 0.75 0.86     32 -> 16 32^3 N = 4    0.78 1.12 | 0.88 1.61
//   16 -> 16 32^3 N = 4     0.90 1.49 | 0.87 1.50     128 -> 128 4^3         1.02 1.58 | 1.10 1.58
// bf16 Winograd beats fp32 Winograd wherever it is taken; against the direct bf16 kernel it loses
// below 32 channels on either side (one or two vectors of output channels per GEMM tile, and the
// transforms weigh as much as the products) and on grids of fewer than 512 positions (the weight
// transform once per call). Hence: at least 32 channels on either side and 512 positions over the batch.
// Until session 15 also 48 x 48 channel pairs or 16^3 per item: at 1 thread (above) the direct kernel won
// at 32 -> 32 on long rows, and session 12's wider rule lost at 2 threads (docs/kernels.md "Session 12: bf16
// at 32 channels"). Session 15, 2 threads, wall time (a throw-away driver calling conv3d_fwd (fp32),
// conv3d_fwd_bf16 and winograd_fwd_bf16, the backward-data overwriting, round robin, median of 7, in
// SCHED_FIFO bursts; docs/kernels.md "Session 15: bf16 dispatch at 2 threads"), ms fp32 Winograd / direct
// bf16 / bf16 Winograd, VM near state (core round trip 53-114 ns, 3-4 rounds) | far (280-361 ns, 5 rounds):
//   32 -> 32 64^3  fwd   17.7-18.0 / 19.0-19.4 / 13.0-13.5  | 23.4-28.9 / 19.8-21.9 / 18.5-23.2
//                  bwdd  17.6-17.8 / 20.6-20.8 / 12.8-12.9  | 23.0-28.6 / 21.3-24.5 / 18.4-23.1
//   64 -> 32 64^3  fwd   32.5-32.8 / 36.4-36.7 / 22.6-22.9  | 34.9-37.8 / 38.0-41.1 / 28.5-32.0
//                  bwdd  31.2-31.6 / 39.9-40.4 / 21.2-21.8  | 39.2-42.4 / 40.2-46.1 / 29.9-38.4
//   32 -> 64 32^3  fwd   3.73-3.78 / 4.60-4.65 / 2.38-2.44  | 4.95-5.26 / 4.68-4.77 / 3.56-3.67
//                  bwdd  3.89-3.96 / 4.71-4.79 / 2.48-2.54  | 4.40-4.70 / 5.02-5.14 / 3.21-3.52
// (the far state's 32 -> 32 64^3 forward is a tie, bf16 Winograd ahead by 4-6 % in 3 rounds of 5, behind
// by 2 and 6 % in 2), and the steps: paper-64 bf16 VAE 1 0.87-0.93 -> 0.68-0.71 s near, 0.95-0.99 -> 0.81-0.85
// far; refiner 1 1.07-1.12 -> 0.97-0.99 near, 1.21-1.25 -> 1.17-1.21 far.
// (16-channel shapes flip to the direct kernel in the far state, direct bf16 / bf16 Winograd: 16 -> 16
// 32^3 N = 4 fwd 3.10-3.19 / 3.01-3.25 near, 3.64-3.71 / 4.88-5.28 far; 48 -> 16 32^3 N = 4 bwdd 9.14-9.46 /
// 6.93-7.16 near, 9.41-9.55 / 12.37-13.19 far: they stayed direct.)
// Session 16 (h163): since session 15's per-thread scratch the far state no longer flips them, and at 16
// channels the direct bf16 kernel ran slower than even the fp32 Winograd, so from 16 channels on either side
// on 16384 positions over the batch (the tiny-32 shapes measured; smaller 16-channel grids not). 2 threads,
// wall time, genudc bench ops --threads 2 --repeats 5 --split --precision bf16 in SCHED_FIFO bursts
// (/work/s16/rt_ab.sh), ms fp32 Winograd (the fp32 column) / direct bf16 (before) / bf16 Winograd (now),
// far state (263-300 ns; 48 -> 16 round 1 near, 86 ns), 2 rounds:
//   16 -> 16 32^3 N = 4  fwd  3.38-5.49 / 3.71-5.69 / 3.02-4.67   bwdd 3.19-5.26 / 3.89-5.92 / 3.05-4.68
//   32 -> 16 32^3 N = 4  fwd  5.76-5.88 / 5.94-6.79 / 4.01-4.06   bwdd 5.03-5.08 / 6.02-6.45 / 4.22-4.32
//   48 -> 16 32^3 N = 4  fwd  7.96-8.08 / 9.69-9.84 / 6.89-7.05   bwdd 7.61-7.62 / 9.15-9.59 / 6.53-6.64
//   16 -> 32 16^3 N = 4  fwd  0.77-0.82 / 0.80-0.83 / 0.61-0.63   bwdd 0.85-0.86 / 1.04-1.06 / 0.60-0.64
// (the tiny-32 VAE's and refiner's 16-channel level; docs/kernels.md "Session 16: the tiny-32 bf16 step").
bool winograd_bf16_takes(const Conv3dShape& s) {
  const int64_t positions = int64_t(s.N) * s.D * s.H * s.W;
  const bool wide = s.Cin >= 32 && s.Cout >= 32 && positions >= 512;
  const bool narrow = s.Cin >= 16 && s.Cout >= 16 && positions >= 16384;
  return has_avx512_bf16() && winograd_shape(s) && (wide || narrow);
}

}  // namespace genudc
