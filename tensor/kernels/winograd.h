// Winograd F(2x2x2, 3x3x3) for the fp32 forward and backward-data of conv3d with K = 3, stride 1, pad 1
// (Lavin & Gray 2016, in 3-D): per 2^3 output tile, a 4^3 input tile is transformed (B^T d B per axis),
// multiplied position-wise with the transformed weights (G g G^T per axis) over the channels, one GEMM
// per transform position (64), and transformed back (A^T m A per axis): 64 multiplies per (input,
// output) channel pair and tile of 8 outputs instead of 27 * 8 = 216, 3.375x fewer.
// Backward-data of k3 s1 p1 is the same convolution of gy with the weights transposed (in <-> out) and
// flipped spatially. Layouts and blocking: winograd_simd.h; figures: docs/kernels.md, "Session 9".
#pragma once
#include <cstdint>
#include <type_traits>

#include "conv3d.h"
#include "conv3d_plan.h"
#include "tensor/cpu.h"

namespace genudc {

// The dispatch rule of conv3d_fwd / conv3d_bwd_data (conv3d_fast.cpp): true where Winograd measured
// faster than the direct kernel for the best ISA (winograd_fwd.cpp quotes the measurements).
bool winograd_takes(const Conv3dShape& s);
// The forward's rule: winograd_takes, and also 8 .. 15 output channels from at least 32 input ones.
bool winograd_fwd_takes(const Conv3dShape& s);
// The backward-data's: the same shapes (from session 13; winograd_fwd.cpp quotes the measurements).
bool winograd_bwd_data_takes(const Conv3dShape& s);

// The Winograd kernels for one ISA, taken for any fp32 k3 s1 p1 shape (tests force them with these);
// false, touching nothing, for other shapes. fwd OVERWRITES y (+ b, b may be null); up = 2: x is the
// (N, Cin, D / 2, H / 2, W / 2) grid whose nearest 2x upsampling is convolved (even D, H, W), packed
// as pack_grid does (the same bits as upsampling first). res (y's shape, or null): y = res + (conv + b),
// added as each value is stored (the bits of conv then add(res, y)). bwd_data ADDS into gx, or overwrites it.
bool winograd_fwd(Isa isa, const Conv3dShape& s, const float* x, const float* w, const float* b, float* y,
                  int up = 1, const float* res = nullptr);
bool winograd_bwd_data(Isa isa, const Conv3dShape& s, const float* gy, const float* w, float* gx,
                       bool overwrite = false);

// The same in bf16 (winograd_fwd.cpp, winograd_avx512bf16.cpp): the transforms in fp32 as above, V and U rounded to bf16 pairs
// along the input channels (round to nearest even: winograd_avx512bf16.cpp), the 64 GEMMs on vdpbf16ps with
// fp32 sums; up and res as above. False, touching nothing, for other shapes or without AVX512-BF16
// (has_avx512_bf16).
bool winograd_bf16_takes(const Conv3dShape& s);  // the dispatch rule for Precision::bf16 (measured)
bool winograd_fwd_bf16(const Conv3dShape& s, const float* x, const float* w, const float* b, float* y, int up = 1,
                       const float* res = nullptr);
bool winograd_bwd_data_bf16(const Conv3dShape& s, const float* gy, const float* w, float* gx, bool overwrite = false);

namespace conv3d_detail {
// conv3d_pack.h's (defined in conv3d_pack.cpp): plane z of item n of pack_grid's grid g, block nb at d + nb * g.plane()
void pack_grid_plane(const float* src, int C, int D, int H, int W, const GridMargins& M, const BlockedGrid& g, int n,
                     int z, float* d, float* f, int up);
}  // namespace conv3d_detail

namespace winograd_detail {

constexpr int kPositions = 64;  // 4^3 transform-domain positions per tile
constexpr int kRingSlots = 4;   // z-planes of the packed source per thread: the 4 a tile reads
constexpr int kRowTile = 12;    // tiles per GEMM register tile (AVX-512: 12 x 2 vectors; AVX2 runs 2 x 6)

// Items of V and U: float, or Bf16Pair (two consecutive input channels, the lower in the low half).
template <class Item>
constexpr int kChannelsPerItem = std::is_same_v<Item, conv3d_detail::Bf16Pair> ? 2 : 1;

// One call of the driver: dst (N, Oc, OD, OH, OW) NCDHW from the source x (N, Ci, D / up, H / up, W / up) NCDHW,
// read as the grid pack_grid(x, N, Ci, D, H, W, VB, margin, up) would write, (N, CinP / VB, Z, Y, X, VB) with
// zero margins: the first input of tile (tz, ty, tx) is its cell (2 tz + off, 2 ty + off, 2 tx + off). That grid
// is never written whole: each thread packs the z-planes its tiles read into a ring of kRingSlots planes in
// its scratch (winograd_simd.h). KP = CinP / kChannelsPerItem<Item>: items per row of V and U.
template <class Item>
struct WinogradPlanT {
  conv3d_detail::BlockedGrid src;  // the packed grid's geometry (data null)
  const float* x = nullptr;        // the source, NCDHW (N, Ci, D / up, H / up, W / up)
  int Ci = 0, D = 0, H = 0, W = 0, up = 1, margin = 1;  // pack_grid's arguments (margin: per side)
  int off = 0;
  int64_t slot = 0;                // floats per ring slot, one z-plane of every channel block: NB * Y * X * VB
  const Item* u = nullptr;         // (64, KP, CoutP) transformed weights, zero rows and columns past the
                                   // channels, positions upos items apart
  int64_t upos = 0;                // KP * CoutP, and a cache line more on few tiles (winograd_fwd.cpp)
  int CinP = 0, CoutP = 0;      // channels rounded up to VB
  int CC = 0;                   // output channels per pass over the 64 GEMMs (a multiple of VB dividing CoutP)
  int Oc = 0, OD = 0, OH = 0, OW = 0;
  int TD = 0, TH = 0, TW = 0;   // tiles per axis: ceil(extent / 2)
  int T = 0;                    // tiles per block (a multiple of kRowTile): a task
  float* dst = nullptr;
  const float* bias = nullptr;  // (Oc) or null
  bool accumulate = false;      // dst += (backward-data) or = (forward, overwrite)
  const float* residual = nullptr;  // forward: dst = residual + conv (dst's shape), added last, or null
  bool stream = false;          // =: whole 64-byte destination rows by non-temporal stores (winograd_fwd.cpp)
  int64_t vtile = 0, mtile = 0; // items per tile of V and M: 64 KP, 64 CC and a cache line (the GEMMs'
                                // rows, which would otherwise share a few L1 sets)
  // each thread's scratch (conv3d_detail::thread_scratch): V (T, 64, KP) items, M (T, 64, CC) floats, the ring's
  // slots, and a row of W * VB floats for pack_grid_plane
  int64_t scratch_floats() const { return T * (vtile + mtile) + kRingSlots * slot + int64_t(W) * src.CBW; }
  int64_t tiles() const { return int64_t(src.N) * TD * TH * TW; }
  int KP() const { return CinP / kChannelsPerItem<Item>; }
};
using WinogradPlan = WinogradPlanT<float>;

// The weight transform of one call: u (64, CinP, CoutP), positions pos_stride items apart (a multiple of
// 16), u[pos][i][o] = (G g G^T)[pos] of the kernel from source channel i to destination channel o:
// w[o][i] (forward), or w[i][o] flipped (transposed: backward-data, whose sources are the forward's
// outputs); zero past Ci, Co. Pairs: u2 (64, CinP / 2, CoutP), the pairs (u[pos][2i][o], u[pos][2i + 1][o])
// rounded (bf16_pair). stream: stored non-temporally (winograd_fwd.cpp). Both ISAs give the same bits.
struct WeightsJob {
  const float* w = nullptr;  // (Cout, Cin, 27) of the conv
  bool transposed = false;
  int Ci = 0, Co = 0;        // source and destination channels: (Cin, Cout), transposed (Cout, Cin)
  int CinP = 0, CoutP = 0;   // rounded up to the ISA's vector (16 or 8)
  int64_t pos_stride = 0;
  bool stream = false;
};
void winograd_weights_avx512(const WeightsJob& j, float* u);
void winograd_weights_avx2(const WeightsJob& j, float* u);
void winograd_weight_pairs_avx512bf16(const WeightsJob& j, conv3d_detail::Bf16Pair* u2);

void winograd_avx512(const WinogradPlan& p);
void winograd_avx2(const WinogradPlan& p);
void winograd_avx512bf16(const WinogradPlanT<conv3d_detail::Bf16Pair>& p);  // only where has_avx512_bf16()

}  // namespace winograd_detail
}  // namespace genudc
