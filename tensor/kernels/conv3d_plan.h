// Internal to the conv3d kernels: the channel-blocked buffers and the two SIMD drivers the
// dispatcher (conv3d_fast.cpp) hands them to. Not part of the public kernel API.
//
// Blocked activation ("NCdhw16c" / "NCdhw8c"): (N, NB, Z, Y, X, CBW) with zero margins around the
// volume; CBW = VB (16 floats for AVX-512, 8 for AVX2), or C itself when C < VB (the Cin = 3 layer
// then packs densely). Packed weights: (OB, SB, K*K*K, CBW, VB): VB output channels innermost, so one
// aligned load gives the weights of VB outputs for one (input channel, tap).
#pragma once
#include <algorithm>
#include <cstdint>
#include <type_traits>
#include <utility>

namespace genudc::conv3d_detail {

// A bf16 operand pair (bf16.h, bf16_pair): the 32-bit item of the bf16 kernels' buffers.
using Bf16Pair = uint32_t;

// The zero cells a blocked grid carries around its volume: lo before the first cell of z, y and x (the
// same in all three: the forward's pad, or how far backward-data's taps reach below 0), hi[0..2] past
// the last cell of z, y, x: the cells the taps of the layer's outputs actually read (gather_margins).
// With stride 2 and even extents the forward's last tap reads the last cell (hi = 0). One int m: m
// cells on every side.
struct GridMargins {
  int lo = 0, hi[3] = {0, 0, 0};
  GridMargins() = default;
  GridMargins(int m) : lo(m), hi{m, m, m} {}  // implicit: an int margin means m per side
};

// Items T: float (fp32 kernels) or Bf16Pair (bf16 kernels: CBW then counts items, see conv3d_bf16.cpp).
template <class T>
struct BlockedGridT {  // (N, NB, Z, Y, X, CBW), 64-byte aligned
  T* data = nullptr;
  int N = 0, NB = 0, CBW = 0, Z = 0, Y = 0, X = 0;
  int64_t plane() const { return int64_t(Y) * X * CBW; }      // items per z-plane of a channel block
  int64_t block() const { return int64_t(Z) * Y * X * CBW; }  // items per channel block
  int64_t batch() const { return block() * NB; }               // items per batch item
};
using BlockedGrid = BlockedGridT<float>;

// x (N, C, D, H, W) as it is, described as a grid of channel blocks of VB (no margins, no copy): for the
// kernels that read NCDHW rows (their plans carry the channel stride D * H * W beside it).
inline BlockedGrid ncdhw_grid(const float* x, int N, int C, int D, int H, int W, int VB) {
  BlockedGrid g;
  g.data = const_cast<float*>(x);  // read only
  g.N = N, g.NB = (C + VB - 1) / VB, g.CBW = std::min(C, VB), g.Z = D, g.Y = H, g.X = W;
  return g;
}

// Items read past the last row by the final tile of a gather (UR <= 16 positions, stride <= 2).
constexpr int64_t kSlackItems = (16 * 2 + 4) * 16;

// A gather convolution, the shared core of forward and backward-data:
//   forward  (transposed = false): dst[n, o, z, y, x] = sum src[n, c, z*s - P + kd, ...] * w[o, c, kd, kh, kw]
//   bwd_data (transposed = true):  dst[n, o, z, y, x] += sum over taps with (z + P - kd) % s == 0 of
//                                  src[n, c, (z + P - kd) / s, ...] * w[o, c, kd, kh, kw]
// src carries gather_margins' zero cells (margin = their lo), so every tap of every row reads inside it.
template <class T>
struct GatherPlanT {
  BlockedGridT<T> src;
  const T* w = nullptr;  // (OB, SB = src.NB, K*K*K, src.CBW, VB)
  int OB = 0, K = 0, stride = 1, pad = 0, margin = 0;  // margin: src's zero cells before z, y, x
  bool transposed = false;
  float* dst = nullptr;  // NCDHW (N, Oc, DZ, DY, DX)
  int Oc = 0, DZ = 0, DY = 0, DX = 0;
  const float* bias = nullptr;  // (Oc) or null; forward only
  bool accumulate = false;      // += into dst (backward) or = (forward)
  float* rowbuf = nullptr;      // per-thread scratch, rowbuf_floats each
  int64_t rowbuf_floats = 0;
  // Set (fp32; w then unset): each thread of the gather's region packs the weights itself,
  // pack_w(pack_ctx, its thread_scratch of w_floats), and reads that copy
  void (*pack_w)(const void* ctx, T* wp) = nullptr;
  const void* pack_ctx = nullptr;
  int64_t w_floats = 0;
  // > 0 (fp32 forward): src.data is x itself, (N, Cin, Z, Y, X) NCDHW without margins, channels this
  // many floats apart (src.CBW full blocks); the taps that read the zero border are skipped per row
  // (Conv3dSimd::gather_rows)
  int64_t src_channel = 0;
  // Set (fp32; src.data then unset, src.Z the planes of a window): each thread packs the source planes
  // its slabs read itself, for src_window destination planes at a time (one item), pack_src(pack_src_ctx,
  // n, first grid plane, planes, src.Z, buffer) into its thread_scratch after its weights, and reads them
  // there (passes of one plane: not one_tile_rows' several). src_n0, src_z0: the batch item and the grid
  // plane src.data starts at (0 for the whole grid).
  void (*pack_src)(const void* ctx, int n, int z0, int nz, int zmax, T* data) = nullptr;
  const void* pack_src_ctx = nullptr;
  int src_window = 0;
  int src_n0 = 0, src_z0 = 0;
};
using GatherPlan = GatherPlanT<float>;

// The most source planes a window of nz destination planes of a gather reads (GatherPlanT::pack_src)
inline int gather_window_planes(int nz, int K, int stride, bool transposed) {
  return transposed ? (nz + K - 2) / stride + 2 : (nz - 1) * stride + K;
}

// Backward-weights: part[task] (KK, CBW, NOC * VB) accumulates x (x) gy over the rows of one chunk.
// bf16: gy items pair two output positions along x (gy.X = ceil(OW / 2)), x items pair x[p], x[p + s].
template <class T>
struct WgradPlanT {
  BlockedGridT<T> x;   // margins: gather_margins(s, false) (lo = pad); or NCDHW (x_channels > 0)
  BlockedGridT<T> gy;  // (N, OB, OD, OH, OW, VB), no margin
  int K = 0, stride = 1, pad = 0;
  // > 0 (fp32): x.data is x itself, (N, x_channels, Z, Y, X) NCDHW without margins; NB and CBW only
  // split the input channels into tasks (wgrad_ncdhw_x)
  int x_channels = 0;
  int chunks = 1;        // row chunks per (oc group, ic block): tasks = groups * x.NB * chunks
  float* part = nullptr; // (tasks, KK, CBW, NOC * VB), zeroed by the task that fills it
  // Set (chunks = 1 only): each task's part is its thread's scratch (part unused), and the task ends with
  // store_part(store_ctx, group, input block, its part), which takes the finished sums to gw (wgrad_with_parts)
  void (*store_part)(const void* ctx, int g, int ib, const float* part) = nullptr;
  const void* store_ctx = nullptr;
};
using WgradPlan = WgradPlanT<float>;

// Register tiles: a gather tile is UR output positions x NOC blocks of VB output channels, NOC =
// kGatherNoc, or kGatherNocShort on rows of at most kShortRow positions (AVX-512; see
// Conv3dSimd::gather); a backward-weights tile is up to 8 input channels x kWgradNoc blocks of VB
// output channels.
constexpr int kGatherNoc = 2;
constexpr int kGatherNocShort = 4;
constexpr int kShortRow = 4;
constexpr int kWgradNoc = 2;
// Stride-2 backward-weights prefetches the next row tile's x rows into L2 (Conv3dWgradSimd::wgrad) when the
// packed x grid exceeds kWgradPrefetchBytes: its first reads of each plane, at 2-position steps, stalled
// on memory (perf: 24 % of the tile's samples on one FMA). Session 13, 1 thread, CPU time, main / new:
// 64 -> 64 16^3 N = 16 (x packed 20 MB) 11.3-11.7 / 10.8-10.9 ms, 32 -> 32 64^3 (35 MB) 13.4-13.8 /
// 13.0-13.3; on the 6-9 MB grids (64 -> 64 32^3, 16 -> 16 32^3 N = 4, 128 -> 128 8^3 N = 16) and 128 -> 128
// 16^3 (2.5 MB), which the caches hold, it cost 2-6 %. Since session 14 the fp32 AVX-512 stride-2 k3
// backward-weights reads x unpacked (conv3d_fast.cpp reads_x_unpacked), so this serves bf16 and AVX2; a
// prefetch of the next tile's NCDHW rows gave no gain there (docs/kernels.md, session 14).
constexpr int64_t kWgradPrefetchBytes = int64_t(16) << 20;
template <class T>
inline bool wgrad_prefetches_x(const WgradPlanT<T>& p) {
  return p.stride == 2 && int64_t(p.x.N) * p.x.batch() * int64_t(sizeof(T)) > kWgradPrefetchBytes;
}
// A gather pass over one weight chunk covers up to kMaxRowsPerPass destination rows, enough rows for
// kTilesPerWeightPass tiles when the cache allows (Conv3dSimd::rows_per_pass).
constexpr int kMaxRowsPerPass = 8;
constexpr int kTilesPerWeightPass = 4;
// Backward-data with stride 2: each class of x positions has about 1/8 of the taps, so a weight chunk
// serves fewer multiply-adds per tile. 1 thread, CPU time, tiles counted per class, 4 -> 8 tiles:
// 16 -> 16 32^3 N = 4 2.22 -> 1.98 ms, 64 -> 64 32^3 and 128 -> 128 16^3 within the noise (4.85 -> 4.89,
// 2.59 -> 2.57 ms); counting them per class (before: per row, twice as many) 2.41 -> 2.22, 5.07 -> 4.85,
// 2.76 -> 2.59 ms.
constexpr int kTilesPerWeightPassS2 = 8;
// The stride-2 forward on rows of one tile whose pass takes a whole plane (rows_per_pass = DY) takes
// this many rows of several planes per pass (Conv3dSimd::gather_rows' nplanes), so a (kd, kh) weight
// chunk serves 16 tiles, not 4, and a task streams its group's weights (884 KiB at 128 -> 128) once per
// 4 planes (session 13: 1 thread, CPU time, 128 -> 128 8^3 N = 16 forward 4.94 / 5.97 / 5.22 / 5.44 ->
// 4.57 / 5.62 / 4.73 / 5.33 ms, 4 alternating rounds). A row of one tile holds at most 16 (position,
// block) vectors, so the rows fit in rowbuf (gather_row_floats).
constexpr int kShortPassRows = 16;
static_assert(kShortPassRows * 16 <= kMaxRowsPerPass * 16 * kGatherNocShort, "gather_row_floats holds the rows");
// Thread t's share [begin, end) of `total` slabs (batch item x plane) among T threads: the packs and
// the gather split their (item, plane) space by the same fraction, so each thread reads back mostly the
// lines it packed (the far state's cross-L3 traffic, docs/kernels.md "Session 14: thread-local packs in
// the far state": 2 threads, far, s2 16 -> 16 32^3 N = 4 fwd 1.76-1.81 -> 0.96 ms, s2 64 -> 64 32^3 3.08-3.22
// -> 2.45-2.47, Winograd 64 -> 64 32^3 7.67-7.91 -> 7.39-7.59; the tiny-32 training step level).
inline std::pair<int64_t, int64_t> thread_share(int64_t total, int t, int T) {
  return {total * t / T, total * (t + 1) / T};
}

inline int vector_floats(bool avx512) { return avx512 ? 16 : 8; }  // VB
// rowbuf floats per thread: the rows of one pass, each rounded up to whole tiles (UR <= 16) of the widest tile.
inline int64_t gather_row_floats(bool avx512, int DX) {
  return int64_t(kMaxRowsPerPass) * (DX + 16) * kGatherNocShort * vector_floats(avx512);
}

// The kw-fused backward-weights tiles (stride 1, K = 3): x positions q = 0 .. OW + 1 of a row, each
// against the taps s with 0 <= q - s < OW (needs OW >= 2): step(q, lo, hi, load) with the tap range
// [lo, hi] as std::integral_constant and load = (q < OW: position q brings a new gy).
template <class Step>
inline void for_each_kw_window(int OW, Step&& step) {
  using S0 = std::integral_constant<int, 0>;
  using S1 = std::integral_constant<int, 1>;
  using S2 = std::integral_constant<int, 2>;
  step(0, S0{}, S0{}, true);
  step(1, S0{}, S1{}, true);
  for (int q = 2; q < OW; ++q) step(q, S0{}, S2{}, true);
  step(OW, S1{}, S2{}, false);
  step(OW + 1, S2{}, S2{}, false);
}

// Layers with at most kSmallOut output channels (the 16 -> 3 output conv), stride 1, K = 3.
constexpr int kSmallOut = 4;
// Their backward-weights: gw (Cout, Cin, 27) += sum over rows of x (x) gy with the roles of the blocked
// kernel swapped, VB input channels per vector and gy broadcast straight from NCDHW (Cout values per
// position). part[task] (27, Cout, VB) per (input block, row chunk), zeroed by its task; then summed
// over the chunks in a fixed order (chunks from the shape only, as WgradPlan's).
struct SmallOutWgradPlan {
  BlockedGrid x;              // (N, NB, D + 2p, H + 2p, W + 2p, VB), margin = pad
  const float* gy = nullptr;  // (N, Cout, OD, OH, OW)
  int Cin = 0, Cout = 0, OD = 0, OH = 0, OW = 0;
  int chunks = 1;             // row chunks per input block: tasks = x.NB * chunks
  float* part = nullptr;      // (tasks, 27, Cout, VB)
  uint32_t* gy_pairs = nullptr;  // the bf16 kernel's: per thread, small_out_pairs_floats (Cout rows of OW + 4
                                 // bf16 pairs, then a padded fp32 row)
};
inline int64_t small_out_pairs_floats(const SmallOutWgradPlan& p) { return int64_t(p.Cout + 1) * (p.OW + 4) + 16; }
// Each fills the plan's parts; the caller sums them into gw (conv3d_fast.cpp).
void conv3d_small_out_wgrad_avx512(const SmallOutWgradPlan& p);
void conv3d_small_out_wgrad_avx512bf16(const SmallOutWgradPlan& p);  // VB = 16

void conv3d_gather_avx512(const GatherPlan& p);
void conv3d_gather_avx2(const GatherPlan& p);
void conv3d_wgrad_avx512(const WgradPlan& p);
void conv3d_wgrad_avx2(const WgradPlan& p);
void conv3d_gather_avx512bf16(const GatherPlanT<Bf16Pair>& p);
void conv3d_wgrad_avx512bf16(const WgradPlanT<Bf16Pair>& p);

}  // namespace genudc::conv3d_detail
