// Winograd F(2x2x2, 3x3x3) backward-weights of a k3 s1 p1 conv3d (fp32 on AVX-512, bf16 on AVX512-BF16),
// internal to the conv3d dispatcher (conv3d_fast.cpp). docs/kernels.md "Session 9: Winograd
// backward-weights", "Session 10: bf16 Winograd backward-weights" and "Session 11: Winograd
// backward-weights".
//
// 1-D, per output tile of 2 (inputs d: 4, taps g: 3): y = A^T [(G g) .* (B^T d)], so
//   dL/dg = G^T [(A dy) .* (B^T d)];  in 3-D per transform position p (4 x 4 x 4 = 64) a sum over tiles
//   dW~[p][o][c] = sum_tiles dY~[p][tile][o] * X~[p][tile][c]   (one GEMM per p, its K the tiles)
//   gw[o][c][k] += (G^T (x) G^T (x) G^T) dW~[.][o][c]            (64 -> 27 per channel pair)
// 64 products per tile and channel pair instead of 8 * 27 = 216 (3.375x fewer). In bf16 the transforms
// stay fp32 and are rounded to bf16 as they are stored, in pairs of consecutive tiles (the GEMMs' K),
// and the GEMMs accumulate in fp32 (vdpbf16ps); dW~ and G^T are fp32.
#pragma once
#include <cstdint>

#include "conv3d.h"
#include "thread_scratch.h"  // X~, dY~, the slab and the sum's rows: per thread

namespace genudc::conv3d_detail {

constexpr int kWinoP = 64;  // transform positions (4 x 4 x 4)

// One call's geometry and buffers (plain data: the AVX-512 kernel's TU sees no inline code of others).
// Tiles t = ((n * TD + td) * TH + th) * TW + tw, in blocks of T. chunks = 1: the threads share each
// block (its transforms, then its 64 position GEMMs), summed into one dW~ block after block (2 barriers
// a block: taken for few blocks). chunks > 1: chunk ch takes blocks [ch * blocks / chunks, (ch + 1) *
// blocks / chunks) into its own dW~, a thread a contiguous run of chunks in its thread_scratch
// (thread_scratch.h); summed after, in order.
struct WinoWgradPlan {
  const float* x = nullptr;   // (N, Cin, D / up, H / up, W / up), NCDHW; up = 2: read as its nearest 2x upsampling
  const float* gy = nullptr;  // (N, Cout, D, H, W), NCDHW
  int N = 0, D = 0, H = 0, W = 0, Cin = 0, Cout = 0, up = 1;
  int CB = 0, OB = 0;          // channel blocks of 16: Cin, Cout (rounded up, zero tails)
  int TD = 0, TH = 0, TW = 0;  // tiles per axis: ceil(extent / 2)
  int T = 0, chunks = 0;       // tiles per block, chunks of blocks
  // dW~ (chunks, 64, OB * 16, CB * 16), overwritten, positions dq floats apart (a cache line more than
  // OB * CB * 256: the G^T reads 64 positions at once), chunks dchunk = 64 dq apart
  float* dw = nullptr;
  int64_t dq = 0, dchunk = 0;
  // X~ and dY~ of one block, shared (chunks = 1: xt, gt) or per thread: (64, K, CB * 16) and (64, OB * 16, ldk)
  // items (fp32: K = ldk = T; bf16: K = ldk = T / 2 pairs of tiles, 4 bytes each too) with the positions
  // q xq / gq items apart, a cache line more than K or OB * 16 rows: a power-of-two q-stride put a
  // tile's 64 stores in one L1 set (the transforms took 2x the GEMMs' time at 64 -> 64 16^3).
  float* xt = nullptr;
  float* gt = nullptr;
  int64_t xq = 0, gq = 0, ldk = 0;
  // x's cell rows of a segment of a block (one n, td) and 16 channels, channel-blocked, per thread
  int64_t slab_floats = 0;
  int64_t ntiles() const { return int64_t(N) * TD * TH * TW; }
};

// conv3d_pack.h's NCDHW row transpose (d[x * CBW + c] = s[c * cs + x] for x < W, c < cnt), declared
// here too: the AVX-512 TUs take no inline code from conv3d_pack.h.
void transpose_row(const float* s, int64_t cs, int W, int cnt, int CBW, float* d);

// The rows [*o0, *o1) of dW~ thread t of T computes (chunks = 1) and sums (both modes): a contiguous
// share of the OB * 16 rows in 8s, so that the sum reads the rows its thread wrote.
void winograd_wgrad_rows(const WinoWgradPlan& p, int t, int T, int* o0, int* o1);

// Fills p.dw: each dW~ summed over its blocks in order (the same bits on any thread count).
// fp32 items; bf16 pairs (winograd_wgrad_avx512bf16.cpp, only where has_avx512_bf16()).
void winograd_wgrad_dw_avx512(const WinoWgradPlan& p);
void winograd_wgrad_dw_avx512bf16(const WinoWgradPlan& p);

// The shapes the kernel takes: k3 s1 p1 with at least 16 input and output channels.
bool winograd_wgrad_accepts(const Conv3dShape& s);
// Where the dispatcher runs it, fp32 on AVX-512 and bf16 where has_avx512_bf16() (measured faster
// than the direct backward-weights of the precision, and in bf16 than the fp32 Winograd).
bool winograd_wgrad_preferred(const Conv3dShape& s);
bool winograd_wgrad_bf16_preferred(const Conv3dShape& s);  // the same for Precision::bf16
// gw (Cout, Cin, 3, 3, 3) += the weight gradient of s from x (N, Cin, D, H, W) and gy (N, Cout, D, H, W);
// up = 2: x is (N, Cin, D / 2, H / 2, W / 2) (D, H, W even), read as its nearest 2x upsampling. The bias
// gradient is the caller's. The blocks depend on the shape only, the chunks past 2 threads on the
// thread count too: the same bits on 1 and 2 threads. overwrite: gw = 0 + the gradient (the bits of += onto
// zeros, gw not read). Requires AVX-512 and winograd_wgrad_accepts(s).
void winograd_wgrad(const Conv3dShape& s, const float* x, const float* gy, float* gw, int up = 1,
                    bool overwrite = false);
// The same in bf16 (X~ and dY~ rounded); false, touching nothing, unless has_avx512_bf16() and
// winograd_wgrad_accepts(s) (and even D, H, W for up = 2).
bool winograd_wgrad_bf16(const Conv3dShape& s, const float* x, const float* gy, float* gw, int up = 1,
                         bool overwrite = false);

}  // namespace genudc::conv3d_detail
