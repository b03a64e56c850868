// The conv3d repacking shared by the fp32 and bf16 dispatchers (conv3d_pack.h): NCDHW -> channel-
// blocked rows through 8x8 register transposes, the weight packing, the bias gradient.
#include "conv3d_pack.h"

#include <immintrin.h>

#include <algorithm>
#include <type_traits>
#include <utility>

#include "bf16.h"
#include "thread_scratch.h"
#include "transpose8.h"

namespace genudc::conv3d_detail {

bool simd_accepts(const Conv3dShape& s) {
  return s.N > 0 && s.Cin > 0 && s.Cout > 0 && (s.K == 1 || s.K == 3) && (s.stride == 1 || s.stride == 2) &&
         (s.pad == 0 || s.pad == 1) && s.OD() > 0 && s.OH() > 0 && s.OW() > 0;
}

// d[x * CBW + c] = s[c * cs + x] for x < W, c < cnt: one row of NCDHW into the blocked layout. Full
// blocks of 8 channels go through 8x8 in-register transposes (AVX2, also the AVX-512 path's: the
// copy is memory-bound); the tails are scalar.
void transpose_row(const float* s, int64_t cs, int W, int cnt, int CBW, float* d) {
  int c0 = 0;
  for (; c0 + 8 <= cnt; c0 += 8) {
    const float* sc = s + c0 * cs;
    int x = 0;
    for (; x + 8 <= W; x += 8) {
      __m256 r[8];
      for (int c = 0; c < 8; ++c) r[c] = _mm256_loadu_ps(sc + c * cs + x);
      transpose8x8(r);  // r[k]: column x + k of the 8 channels
      float* dx = d + int64_t(x) * CBW + c0;
      for (int k = 0; k < 8; ++k) _mm256_storeu_ps(dx + k * CBW, r[k]);
    }
    for (; x < W; ++x)
      for (int c = 0; c < 8; ++c) d[int64_t(x) * CBW + c0 + c] = sc[c * cs + x];
  }
  for (int x = 0; x < W; ++x)
    for (int c = c0; c < cnt; ++c) d[int64_t(x) * CBW + c] = s[c * cs + x];
}

namespace {

// Channel block nb of plane z (margins included) of item n of a blocked grid g (its geometry set, CBW
// channels per block) from NCDHW src into dz (Y * X * CBW elements): floats, or bf16 (uint16_t) elements in
// the same order, rounded row by row (one pass over the operand instead of packing then rounding), zero
// margins and channel tails. f: W * CBW floats of scratch (bf16, or up = 2). up = 2: src is
// (N, C, D / 2, H / 2, W / 2), read as its nearest 2x upsampling (fp32 only).
template <class E>
void pack_block_plane(const float* src, int C, int D, int H, int W, const GridMargins& M, const BlockedGrid& g,
                      int n, int z, int nb, E* dz, float* f, int up) {
  const int CBW = g.CBW, lo = M.lo;
  const int64_t plane = int64_t(g.Y) * g.X * CBW, row = int64_t(g.X) * CBW;
  constexpr bool kRound = std::is_same_v<E, uint16_t>;
  const int SD = D / up, SH = H / up, SW = W / up;  // source extents
  const int cnt = std::min(CBW, C - nb * CBW);     // real channels in this block
  if (z < lo || z >= D + lo || cnt < CBW) {  // margin plane, or a channel tail to zero
    std::memset(dz, 0, plane * sizeof(E));
    if (z < lo || z >= D + lo) return;
  } else if (g.Y > H || g.X > W) {  // zero only the margins the copy below leaves
    std::memset(dz, 0, lo * row * sizeof(E));
    std::memset(dz + (H + lo) * row, 0, M.hi[1] * row * sizeof(E));
    for (int y = lo; y < H + lo; ++y) {
      std::memset(dz + y * row, 0, int64_t(lo) * CBW * sizeof(E));
      std::memset(dz + y * row + int64_t(W + lo) * CBW, 0, int64_t(M.hi[2]) * CBW * sizeof(E));
    }
  }
  for (int y = lo; y < H + lo; ++y) {
    const float* s = src + (((int64_t(n) * C + nb * CBW) * SD + (z - lo) / up) * SH + (y - lo) / up) * SW;
    const int64_t cs = int64_t(SD) * SH * SW;  // channel stride of the source
    E* d = dz + (int64_t(y) * g.X + lo) * CBW;
    if constexpr (!kRound) {
      if (up > 1) {  // the source row's SW positions, each written twice
        if (cnt < CBW) std::memset(f, 0, int64_t(SW) * CBW * sizeof(float));
        transpose_row(s, cs, SW, cnt, CBW, f);
        for (int x = 0; x < SW; ++x) {
          std::memcpy(d + int64_t(2 * x) * CBW, f + int64_t(x) * CBW, CBW * sizeof(float));
          std::memcpy(d + int64_t(2 * x + 1) * CBW, f + int64_t(x) * CBW, CBW * sizeof(float));
        }
        continue;
      }
    }
    if constexpr (kRound) {
      if (cnt < CBW) std::memset(f, 0, int64_t(W) * CBW * sizeof(float));
      transpose_row(s, cs, W, cnt, CBW, f);
      bf16_from_float(f, int64_t(W) * CBW, d);
    } else {
      transpose_row(s, cs, W, cnt, CBW, d);
    }
  }
}

// Every row of g (pack_block_plane's arguments) into data, plus kSlackItems zeros at the end, the planes
// split over the threads.
template <class E>
void pack_rows(const float* src, int C, int D, int H, int W, const GridMargins& M, const BlockedGrid& g, E* data,
               int up = 1) {
  const int64_t plane = int64_t(g.Y) * g.X * g.CBW;
  std::memset(data + g.batch() * g.N, 0, kSlackItems * sizeof(E));
  constexpr bool kRound = std::is_same_v<E, uint16_t>;
  // bf16: a float row per thread; upsampled: a transposed source row per thread
  Workspace rows_ws(kRound || up > 1 ? int64_t(W) * g.CBW * omp_get_max_threads() : 0);
  const profiler::Region region("conv3d.pack_grid");
#pragma omp parallel firstprivate(region)
  {
    const auto [begin, end] = thread_share(int64_t(g.N) * g.Z, omp_get_thread_num(), omp_get_num_threads());
    float* f = kRound || up > 1 ? rows_ws.data + int64_t(omp_get_thread_num()) * W * g.CBW : nullptr;
    for (int64_t slab = begin; slab < end; ++slab)
      for (int nb = 0; nb < g.NB; ++nb) {
        const int n = int(slab / g.Z), z = int(slab % g.Z);
        pack_block_plane(src, C, D, H, W, M, g, n, z, nb, data + n * g.batch() + nb * g.block() + z * plane, f, up);
      }
  }
}

BlockedGrid grid_geometry(int N, int C, int D, int H, int W, int CBW, const GridMargins& M) {
  BlockedGrid g;
  g.N = N, g.CBW = CBW, g.NB = (C + CBW - 1) / CBW;
  g.Z = D + M.lo + M.hi[0], g.Y = H + M.lo + M.hi[1], g.X = W + M.lo + M.hi[2];
  return g;
}

}  // namespace

BlockedGrid pack_grid(const float* src, int N, int C, int D, int H, int W, int CBW, GridMargins M, Workspace& ws,
                      int up) {
  BlockedGrid g = grid_geometry(N, C, D, H, W, CBW, M);
  ws = Workspace(g.batch() * N + kSlackItems);
  g.data = ws.data;
  pack_rows(src, C, D, H, W, M, g, g.data, up);
  return g;
}

void pack_grid_plane(const float* src, int C, int D, int H, int W, const GridMargins& M, const BlockedGrid& g, int n,
                     int z, float* d, float* f, int up) {
  for (int nb = 0; nb < g.NB; ++nb) pack_block_plane(src, C, D, H, W, M, g, n, z, nb, d + nb * g.plane(), f, up);
}

BlockedGridT<Bf16Pair> pack_grid_bf16(const float* src, int N, int C, int D, int H, int W, int CBW, GridMargins M,
                                      Workspace& ws) {
  const BlockedGrid g = grid_geometry(N, C, D, H, W, CBW, M);
  const int64_t elements = g.batch() * N + kSlackItems;  // even: CBW and kSlackItems are
  ws = Workspace(elements / 2);
  pack_rows(src, C, D, H, W, M, g, reinterpret_cast<uint16_t*>(ws.data));
  return {reinterpret_cast<Bf16Pair*>(ws.data), g.N, g.NB, g.CBW / 2, g.Z, g.Y, g.X};
}

BlockedGridT<Bf16Pair> pack_grid_pairs_x(const float* src, int N, int C, int D, int H, int W, int CBW, GridMargins M,
                                         int step, int partner, int out_X, Workspace& ws) {
  const BlockedGrid g = grid_geometry(N, C, D, H, W, CBW, M);
  BlockedGridT<Bf16Pair> o{nullptr, g.N, g.NB, g.CBW, g.Z, g.Y, out_X};
  ws = Workspace(o.batch() * o.N);
  o.data = reinterpret_cast<Bf16Pair*>(ws.data);
  const int64_t out_row = int64_t(out_X) * CBW, cs = int64_t(D) * H * W;  // items per row, source channel stride
  Workspace rows_ws(int64_t(g.X) * CBW * omp_get_max_threads());  // a padded fp32 row per thread
  const profiler::Region region("conv3d.pack_grid");
#pragma omp parallel for collapse(3) schedule(guided) firstprivate(region)
  for (int n = 0; n < N; ++n)
    for (int nb = 0; nb < g.NB; ++nb)
      for (int z = 0; z < g.Z; ++z) {
        Bf16Pair* dz = o.data + n * o.batch() + nb * o.block() + int64_t(z) * g.Y * out_row;
        if (z < M.lo || z >= D + M.lo) {  // margin plane
          std::memset(dz, 0, g.Y * out_row * sizeof(Bf16Pair));
          continue;
        }
        const int cnt = std::min(CBW, C - nb * CBW);  // real channels in this block
        float* f = rows_ws.data + int64_t(omp_get_thread_num()) * g.X * CBW;
        for (int y = 0; y < g.Y; ++y) {
          if (y < M.lo || y >= H + M.lo) {  // margin row
            std::memset(dz + y * out_row, 0, out_row * sizeof(Bf16Pair));
            continue;
          }
          std::memset(f, 0, int64_t(M.lo) * CBW * sizeof(float));
          std::memset(f + int64_t(W + M.lo) * CBW, 0, int64_t(M.hi[2]) * CBW * sizeof(float));
          if (cnt < CBW) std::memset(f + int64_t(M.lo) * CBW, 0, int64_t(W) * CBW * sizeof(float));
          const float* s = src + (((int64_t(n) * C + nb * CBW) * D + (z - M.lo)) * H + (y - M.lo)) * W;
          transpose_row(s, cs, W, cnt, CBW, f + int64_t(M.lo) * CBW);
          pair_row_avx512(f, g.X, CBW, step, partner, out_X, dz + y * out_row);
        }
      }
  return o;
}

GridMargins gather_margins(const Conv3dShape& s, bool transposed) {
  GridMargins m;
  const std::pair<int, int> extents[3] = {{s.D, s.OD()}, {s.H, s.OH()}, {s.W, s.OW()}};  // (in, out)
  for (int i = 0; i < 3; ++i) {
    const auto [in, out] = extents[i];
    if (!transposed) {  // output o reads input o * stride - pad + k, k < K
      m.lo = s.pad;
      m.hi[i] = std::max(0, (out - 1) * s.stride - s.pad + s.K - 1 - (in - 1));
      continue;
    }
    // destination d in [0, in) reads source (d + pad - k) / stride for the taps k with an exact division
    const int t_lo = s.pad - (s.K - 1), t_hi = in - 1 + s.pad;
    const int q_lo = t_lo < 0 ? -(-t_lo / s.stride) : (t_lo + s.stride - 1) / s.stride;  // ceil(t_lo / stride)
    m.lo = std::max(0, -q_lo);  // the same for z, y, x
    m.hi[i] = std::max(0, t_hi / s.stride - (out - 1));
  }
  return m;
}

BlockedGrid pack_gather_src(const Conv3dShape& s, const float* src, bool transposed, int CBW, Workspace& ws, int up) {
  const GridMargins M = gather_margins(s, transposed);
  if (transposed) return pack_grid(src, s.N, s.Cout, s.OD(), s.OH(), s.OW(), CBW, M, ws);
  return pack_grid(src, s.N, s.Cin, s.D, s.H, s.W, CBW, M, ws, up);
}

SrcPlanes::SrcPlanes(const Conv3dShape& s, const float* src, bool transposed, int CBW)
    : src(src), M(gather_margins(s, transposed)) {
  C = transposed ? s.Cout : s.Cin, D = transposed ? s.OD() : s.D, H = transposed ? s.OH() : s.H;
  W = transposed ? s.OW() : s.W;
  g = grid_geometry(s.N, C, D, H, W, CBW, M);
}

void pack_src_planes(const void* src_planes, int n, int z0, int nz, int zmax, float* data) {
  const SrcPlanes& sp = *static_cast<const SrcPlanes*>(src_planes);
  const BlockedGrid& g = sp.g;
  const int64_t plane = int64_t(g.Y) * g.X * g.CBW;
  for (int nb = 0; nb < g.NB; ++nb)
    for (int z = z0; z < z0 + nz; ++z)
      pack_block_plane(sp.src, sp.C, sp.D, sp.H, sp.W, sp.M, g, n, z, nb,
                       data + (int64_t(nb) * zmax + z - z0) * plane, static_cast<float*>(nullptr), 1);
  std::memset(data + g.NB * zmax * plane, 0, kSlackItems * sizeof(float));
}

BlockedGridT<Bf16Pair> pack_gather_src_bf16(const Conv3dShape& s, const float* src, bool transposed, int CBW,
                                            Workspace& ws) {
  const GridMargins M = gather_margins(s, transposed);
  if (transposed) return pack_grid_bf16(src, s.N, s.Cout, s.OD(), s.OH(), s.OW(), CBW, M, ws);
  return pack_grid_bf16(src, s.N, s.Cin, s.D, s.H, s.W, CBW, M, ws);
}

namespace {
// Chunk (ob, sb) of pack_weights as pack_weight_chunk16_avx512's arguments (taps, c_step) where it is a
// full 16 x 16 chunk at K = 3 (VB = 16 is the AVX-512 kernels' layout, vector_floats: AVX-512 is there);
// false otherwise.
bool full_chunk16(const Conv3dShape& s, const float* w, bool transposed, int VB, int CBW, int ob, int sb,
                  const float* taps[16], int64_t& c_step) {
  const int n_out = transposed ? s.Cin : s.Cout, n_in = transposed ? s.Cout : s.Cin;
  if (VB != 16 || CBW != 16 || s.K != 3 || (ob + 1) * VB > n_out || (sb + 1) * CBW > n_in) return false;
  for (int o = 0; o < 16; ++o) {  // w's taps of output ob * VB + o and input sb * CBW
    const int out = ob * VB + o, in = sb * CBW;
    taps[o] = w + (transposed ? int64_t(in) * s.Cin + out : int64_t(out) * s.Cin + in) * 27;
  }
  c_step = transposed ? int64_t(s.Cin) * 27 : 27;
  return true;
}

// Chunk (ob, sb) of pack_weights: KK x CBW x VB floats at chunk (wp's (ob, sb)). Loop order (c, 8 outputs, k): each
// (out, in) pair's KK taps are read as one contiguous run of w, 8 pairs at a time through 8x8 in-register
// transposes (8 taps x 8 outputs), and the chunk written (27 KiB at K = 3 on AVX-512) stays in L1. One float
// at a time, the packing took 10 % of 128 -> 128 16^3 stride-2 forward and backward-data (1 thread, perf),
// 3-4 % after. Full 16 x 16 chunks at K = 3 (AVX-512) go through 16 x 16 transposes instead
// (pack_weight_chunk16_avx512: about 2x faster).
void pack_weight_chunk(const Conv3dShape& s, const float* w, bool transposed, int VB, int CBW, int ob, int sb,
                       float* chunk) {
  const int KK = s.K * s.K * s.K;
  const int n_out = transposed ? s.Cin : s.Cout, n_in = transposed ? s.Cout : s.Cin;
  const int64_t k_step = int64_t(CBW) * VB;  // floats between the taps of one (c, o) in the chunk
  const float* taps16[16];
  int64_t c_step = 0;
  if (full_chunk16(s, w, transposed, VB, CBW, ob, sb, taps16, c_step))
    return pack_weight_chunk16_avx512(taps16, c_step, chunk);
  for (int c = 0; c < CBW; ++c)
    for (int o0 = 0; o0 < VB; o0 += 8) {
      const int in = sb * CBW + c;
      const float* taps[8];  // w's KK taps of outputs o0 .. o0 + 7, null past n_out or n_in
      for (int j = 0; j < 8; ++j) {
        const int out = ob * VB + o0 + j;
        const int oc = transposed ? in : out, ic = transposed ? out : in;
        taps[j] = out < n_out && in < n_in ? w + (int64_t(oc) * s.Cin + ic) * KK : nullptr;
      }
      float* d = chunk + int64_t(c) * VB + o0;  // tap k of output o0 + j at d[k * k_step + j]
      int k0 = 0;
      if (std::all_of(taps, taps + 8, [](const float* t) { return t != nullptr; }))
        for (; k0 + 8 <= KK; k0 += 8) {
          __m256 r[8];
          for (int j = 0; j < 8; ++j) r[j] = _mm256_loadu_ps(taps[j] + k0);
          transpose8x8(r);  // r[k]: tap k0 + k of the 8 outputs
          for (int k = 0; k < 8; ++k) _mm256_storeu_ps(d + (k0 + k) * k_step, r[k]);
        }
      for (int j = 0; j < 8; ++j)
        for (int k = k0; k < KK; ++k) d[k * k_step + j] = taps[j] ? taps[j][k] : 0.f;
    }
}
}  // namespace

void pack_weights(const Conv3dShape& s, const float* w, bool transposed, int VB, int CBW, int OB, int SB,
                  float* wp) {
  const profiler::Region region("conv3d.pack_weights");
#pragma omp parallel for collapse(2) schedule(static) firstprivate(region)
  for (int ob = 0; ob < OB; ++ob)
    for (int sb = 0; sb < SB; ++sb)
      pack_weight_chunk(s, w, transposed, VB, CBW, ob, sb, wp + (int64_t(ob) * SB + sb) * s.K * s.K * s.K * CBW * VB);
}

void pack_weights_serial(const void* weight_pack, float* wp) {
  const WeightPack& k = *static_cast<const WeightPack*>(weight_pack);
  for (int ob = 0; ob < k.OB; ++ob)
    for (int sb = 0; sb < k.SB; ++sb)
      pack_weight_chunk(k.s, k.w, k.transposed, k.VB, k.CBW, ob, sb, wp + (int64_t(ob) * k.SB + sb) * k.s.K * k.s.K * k.s.K * k.CBW * k.VB);
}

void pack_weights_bf16(const Conv3dShape& s, const float* w, bool transposed, int VB, int CBW, int OB, int SB,
                       Bf16Pair* wp) {
  const int KK = s.K * s.K * s.K, half = CBW / 2;
  const profiler::Region region("conv3d.pack_weights");
  // Each chunk packed in fp32 into the thread's scratch (KK x CBW x VB floats, 27 KiB at K = 3, in L1),
  // then paired from there: fp32 (KK, CBW, VB) -> pairs (KK, CBW / 2, VB), item (c2, o) = (w[o][2 c2],
  // w[o][2 c2 + 1]), 8 at a time (bf16_pairs). The same bits as packing all of fp32 into a workspace
  // first and pairing that (before session 17), which wrote and read back a buffer twice the size of the
  // pairs: at 256 -> 256 4^3 N = 1 (7 MiB of fp32 weights for 64 outputs) those two took 0.8 ms of a
  // 1.3-ms bf16 forward (paper-64 diffusion batch 1 profile, far state). (A scalar pairing inside the
  // packing loop made 64->64 8^3 bf16 forward 18 % slower.) Full 16 x 16 chunks at K = 3 are rounded and
  // paired in registers as they are transposed instead (pack_weight_pairs16_avx512), the same bits.
#pragma omp parallel for collapse(2) schedule(static) firstprivate(region)
  for (int ob = 0; ob < OB; ++ob)
    for (int sb = 0; sb < SB; ++sb) {
      Bf16Pair* out = wp + (int64_t(ob) * SB + sb) * KK * half * VB;
      const float* taps16[16];
      int64_t c_step = 0;
      if (full_chunk16(s, w, transposed, VB, CBW, ob, sb, taps16, c_step)) {
        pack_weight_pairs16_avx512(taps16, c_step, out);
        continue;
      }
      float* chunk = thread_scratch(int64_t(KK) * CBW * VB);
      pack_weight_chunk(s, w, transposed, VB, CBW, ob, sb, chunk);
      for (int k = 0; k < KK; ++k)
        for (int c2 = 0; c2 < half; ++c2) {
          const float* lo = chunk + (int64_t(k) * CBW + 2 * c2) * VB;
          bf16_pairs(lo, lo + VB, VB, out + (int64_t(k) * half + c2) * VB);
        }
    }
}

float sum_floats(const float* x, int64_t n) {
  constexpr int kLanes = 32;  // 4 vectors of independent partial sums (not one dependent chain)
  float lanes[kLanes] = {};
  int64_t i = 0;
  for (; i + kLanes <= n; i += kLanes)
    for (int j = 0; j < kLanes; ++j) lanes[j] += x[i + j];
  for (int j = 0; i < n; ++i, ++j) lanes[j] += x[i];
  double s = 0.0;
  for (float l : lanes) s += l;
  return float(s);
}

void add_bias_grad(const Conv3dShape& s, const float* gy, float* gb) {
  const int64_t OS = int64_t(s.OD()) * s.OH() * s.OW();
  const profiler::Region region("conv3d.bias_grad");
#pragma omp parallel for schedule(static) firstprivate(region)
  for (int oc = 0; oc < s.Cout; ++oc) {
    double acc = 0.0;
    for (int n = 0; n < s.N; ++n) acc += sum_floats(gy + (int64_t(n) * s.Cout + oc) * OS, OS);
    gb[oc] += float(acc);
  }
}

}  // namespace genudc::conv3d_detail
