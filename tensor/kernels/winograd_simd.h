// Winograd F(2x2x2, 3x3x3) driver over the xsimd Arch and the item T of V and U (instantiated in
// winograd_avx512.cpp and winograd_avx2.cpp for float, winograd_avx512bf16.cpp for Bf16Pair, each
// built with its own flags). Plan and contracts: winograd.h; transforms: winograd_transform.h.
//
// Tiles of 2^3 outputs are numbered (n, tz, ty, tx) row-major; a block of T consecutive tiles is one
// task (OpenMP over blocks, each output element written by the one task owning its tile, so the bits
// do not depend on the thread count). Per block, in the calling thread's scratch:
//   1. input transform (fp32): V (T, 64, KP) (tiles vtile apart), V[t][pos][c] = (B^T d B)[pos] of tile t,
//      channel c (bf16: rounded, item c / 2), VB channels at a time from the channel-blocked source (its
//      zero margins are the padding), run by run of tiles along x (input_run);
//   2. per pass over CC output channels, M (T, 64, CC) fp32 (tiles mtile apart): 64 GEMMs
//      M[:, pos] (T, CC) = V[:, pos] (T, KP) @ U[pos] (KP, CC),
//      register tiles of MR tiles x 2 vectors of output channels, the KP sum in registers (Ops::madd:
//      an FMA, or a vdpbf16ps of two channels);
//   3. output transform A^T m A (+ bias) of each tile into dst (NCDHW), tails past the extents cut.
#pragma once
#include <omp.h>

#include <algorithm>
#include <cstdint>
#include <xsimd/xsimd.hpp>

#include "share_queue.h"
#include "tensor/profiler.h"
#include "thread_scratch.h"
#include "transpose8.h"
#include "winograd.h"
#include "winograd_transform.h"

namespace genudc::winograd_detail {

// What the driver does with items T: store a transformed input vector (VB channels) into V, and the
// GEMMs' operands: load (a vector of U), bcast (one item of V) and madd (acc += a * b over the item).
template <class Arch, class T>
struct WinogradOps;

template <class Arch>
struct WinogradOps<Arch, float> {
  using B = xsimd::batch<float, Arch>;
  using V = B;
  static void store_v(B a, float* v) { a.store_aligned(v); }
  static V load(const float* p) { return B::load_aligned(p); }
  static V bcast(const float* p) { return B(*p); }
  static B madd(V a, V b, B acc) { return xsimd::fma(a, b, acc); }
};

template <class Arch, class T = float>
struct WinogradSimd {
  using B = xsimd::batch<float, Arch>;
  using Ops = WinogradOps<Arch, T>;
  using Plan = WinogradPlanT<T>;
  static constexpr int VB = int(B::size);
  static constexpr int CPI = kChannelsPerItem<T>;
  static constexpr int MR = VB == 16 ? kRowTile : kRowTile / 2;  // tiles per register tile (32 or 16 registers)
  static constexpr int kRunTiles = 8;  // tiles per output run: 16 positions, a 64-byte row

  struct Tile {
    int n, z, y, x;  // batch item and first output cell
  };
  static Tile tile_at(const Plan& p, int64_t g) {
    const int tx = int(g % p.TW);
    g /= p.TW;
    const int ty = int(g % p.TH);
    g /= p.TH;
    const int tz = int(g % p.TD);
    return {int(g / p.TD), 2 * tz, 2 * ty, 2 * tx};
  }

  // The calling thread's ring of the source's packed z-planes (pack_grid's grid, plane by plane): plane z of
  // item n lives in slot z % kRingSlots (layout (NB, Y, X, VB)), packed by conv3d_detail::pack_grid_plane when a
  // tile first reads it and no slot holds it. A tile reads 4 consecutive planes, so 4 distinct slots; a thread
  // running its blocks in order packs each plane of its share once (2 new planes per tile plane), a block
  // taken from another thread's share (share_queue.h) its first planes again. Replaces the whole packed grid
  // (24 MiB at 64 -> 64 16^3 N = 16) written to memory and read back: docs/kernels.md "Session 17: the
  // Winograd source packed in a ring of planes".
  struct Ring {
    float* slots;  // kRingSlots * p.slot floats
    float* row;    // W * VB floats: pack_grid_plane's scratch (up = 2)
    int64_t held[kRingSlots] = {-1, -1, -1, -1};  // n * Z + z of the plane in each slot, -1: none

    // zp[i] <- plane z0 + i of item n, i < 4, packed if no slot holds it
    void planes(const Plan& p, int n, int z0, const float* zp[4]) {
      for (int i = 0; i < 4; ++i) {
        const int z = z0 + i, k = z % kRingSlots;
        const int64_t key = int64_t(n) * p.src.Z + z;
        float* slot = slots + k * p.slot;
        if (held[k] != key) {
          conv3d_detail::pack_grid_plane(p.x, p.Ci, p.D, p.H, p.W, p.margin, p.src, n, z, slot, row, p.up);
          held[k] = key;
        }
        zp[i] = slot;
      }
    }
  };

  // V[t + e][pos][*] <- the input transforms of the r tiles g .. g + r - 1 (e < r), one run along x of one
  // tile row, every channel block, from the ring's planes: B^T d B along i (z), then j (y), then k (x). Tile e
  // reads the run's x-columns 2 e .. 2 e + 3 (column k: the 4 x 4 cells (i, j) at zp[i] + at + j row + k VB),
  // the last two of which are tile e + 1's first two, so each column is transformed along i and j once (8 1-D
  // transforms) and each tile adds 2 columns and its 16 transforms along k: 32 1-D transforms and 48 loads a
  // tile and channel block (AVX-512; AVX2 64). Until session 18 each tile transformed its own 4^3 cells along
  // k, j, then i (48 transforms, 128 loads): docs/kernels.md "Session 18: the Winograd input transform by
  // columns".
  static void input_run(const Plan& p, int64_t g, int r, int t, T* V, Ring& ring) {
    const Tile c = tile_at(p, g);
    const conv3d_detail::BlockedGrid& s = p.src;
    const int64_t row = int64_t(s.X) * VB, block = s.plane();
    const float* zp[4];  // the run's 4 planes
    ring.planes(p, c.n, c.z + p.off, zp);
    const int64_t first = (c.y + p.off) * row + int64_t(c.x + p.off) * VB;  // the run's first cell in a plane
    for (int cb = 0; cb < s.NB; ++cb) {
      const float* d[4];  // the run's first column, plane i
      for (int i = 0; i < 4; ++i) d[i] = zp[i] + first + cb * block;
      T* v = V + t * p.vtile + cb * (VB / CPI);
      switch (p.KP()) {  // V's position stride a constant, as in gemms
        case 8: input_passes<8>(d, row, r, v, p); break;
        case 16: input_passes<16>(d, row, r, v, p); break;
        case 24: input_passes<24>(d, row, r, v, p); break;
        case 32: input_passes<32>(d, row, r, v, p); break;
        case 48: input_passes<48>(d, row, r, v, p); break;
        case 64: input_passes<64>(d, row, r, v, p); break;
        default: input_passes<0>(d, row, r, v, p);
      }
    }
  }
  template <int KPc>
  static void input_passes(const float* const* d, int64_t row, int r, T* v, const Plan& p) {
    if constexpr (VB == 16) {  // outputs 1 and 2 along i read the same two planes
      input_pass<0, 1, KPc>(d, row, r, v, p);
      input_pass<1, 2, KPc>(d, row, r, v, p);
      input_pass<3, 1, KPc>(d, row, r, v, p);
    } else {  // 16 registers
      input_pass<0, 1, KPc>(d, row, r, v, p);
      input_pass<1, 1, KPc>(d, row, r, v, p);
      input_pass<2, 1, KPc>(d, row, r, v, p);
      input_pass<3, 1, KPc>(d, row, r, v, p);
    }
  }
  // Outputs I0 .. I0 + NI - 1 along i of the run's r tiles, stored at v + e vtile + (16 I + 4 J + K) kp for
  // tile e. Per column, its NI x 4 values c[n][J] (input_at<I0 + n> along i, then input_1d along j); per tile,
  // input_1d along k over its columns c0 .. c3. In 3 NI x 4 registers: c0 and c1 (the previous tile's last two
  // columns) and the new column (c2, then c3).
  template <int I0, int NI, int KPc>  // NI 1 or 2; KPc: KP, or 0 (run time)
  static void input_pass(const float* const* d, int64_t row, int r, T* v, const Plan& p) {
    const int kp = KPc ? KPc : p.KP();
    const auto column = [d, row](int k, B (&col)[NI][4]) {
      for (int j = 0; j < 4; ++j) {
        const auto at = [&](int i) { return B::load_aligned(d[i] + j * row + k * VB); };
        col[0][j] = input_at<I0>(at);
        if constexpr (NI == 2) col[1][j] = input_at<I0 + 1>(at);
      }
      for (int n = 0; n < NI; ++n) input_1d(col[n], 1);
    };
    const auto store = [kp](B a, T* ve, int n, int J, int K) { Ops::store_v(a, ve + (16 * (I0 + n) + 4 * J + K) * kp); };
    B c0[NI][4], c1[NI][4], cn[NI][4];
    column(0, c0);
    column(1, c1);
    for (int e = 0; e < r; ++e, v += p.vtile) {
      column(2 * e + 2, cn);
      for (int n = 0; n < NI; ++n)
        for (int J = 0; J < 4; ++J) {
          store(c0[n][J] - cn[n][J], v, n, J, 0);
          store(c1[n][J] + cn[n][J], v, n, J, 1);
          store(cn[n][J] - c1[n][J], v, n, J, 2);
          c0[n][J] = cn[n][J];  // the next tile's column 0
        }
      column(2 * e + 3, cn);
      for (int n = 0; n < NI; ++n)
        for (int J = 0; J < 4; ++J) {
          store(c1[n][J] - cn[n][J], v, n, J, 3);
          c1[n][J] = cn[n][J];  // its column 1
        }
    }
  }
  static void zero_tile(const Plan& p, int t, T* V) {
    std::fill_n(V + t * p.vtile, kPositions * p.KP(), T(0));
  }

  // c (R, NV * VB) = a (R, K) @ b (K, NV * VB): rows lda, ldb, ldc apart. KPc > 0: K = KPc and lda = V's
  // tile stride for it (vtile = 64 KPc + 16, winograd_fwd.cpp), compile-time constants.
  template <int R, int NV, int KPc = 0>
  static void micro(const T* a, int64_t lda_rt, const T* b, int64_t ldb, int K_rt, float* c, int64_t ldc) {
    const int64_t lda = KPc ? int64_t(kPositions) * KPc + 16 : lda_rt;
    const int K = KPc ? KPc : K_rt;
    B acc[R][NV];
    for (int r = 0; r < R; ++r)
      for (int v = 0; v < NV; ++v) acc[r][v] = B(0.f);
    for (int k = 0; k < K; ++k) {
      typename Ops::V bv[NV];
      for (int v = 0; v < NV; ++v) bv[v] = Ops::load(b + k * ldb + v * VB);
      for (int r = 0; r < R; ++r) {
        const typename Ops::V ar = Ops::bcast(a + r * lda + k);
        for (int v = 0; v < NV; ++v) acc[r][v] = Ops::madd(ar, bv[v], acc[r][v]);
      }
    }
    for (int r = 0; r < R; ++r)
      for (int v = 0; v < NV; ++v) acc[r][v].store_aligned(c + r * ldc + v * VB);
  }

  // M[pos] (rows, cc) = V[pos] (rows, KP) @ U[pos][:, cc0 .. cc0 + cc) for the 64 positions; rows a multiple of MR.
  // KP of 16, 32, 48 and 64 items with V's tile stride a compile-time constant: the MR rows of a register tile are
  // then one pointer and constant displacements. At run time the compiler kept the 12 rows' addresses in
  // general registers and spilled them to vector registers and the stack (perf, 16 -> 16 32^3 N = 4:
  // vmovq xmm -> gpr and a stack load took a quarter of the driver's samples inside micro<12, 1>).
  // bf16 pairs: KP 8 and 24 too (16 and 48 channels; session 16, docs/kernels.md "Session 16: the tiny-32
  // bf16 step": they had run the run-time strides since bf16 Winograd took them).
  static void gemms(const Plan& p, const T* V, int rows, int cc0, int cc, float* M) {
    switch (p.KP()) {
      case 8: return gemms_kp<8>(p, V, rows, cc0, cc, M);
      case 16: return gemms_kp<16>(p, V, rows, cc0, cc, M);
      case 24: return gemms_kp<24>(p, V, rows, cc0, cc, M);
      case 32: return gemms_kp<32>(p, V, rows, cc0, cc, M);
      case 48: return gemms_kp<48>(p, V, rows, cc0, cc, M);
      case 64: return gemms_kp<64>(p, V, rows, cc0, cc, M);
      default: return gemms_kp<0>(p, V, rows, cc0, cc, M);
    }
  }
  template <int KPc>
  static void gemms_kp(const Plan& p, const T* V, int rows, int cc0, int cc, float* M) {
    const int KP = p.KP();
    for (int pos = 0; pos < kPositions; ++pos) {
      const T* a = V + pos * KP;
      const T* u = p.u + pos * p.upos + cc0;
      float* m = M + pos * p.CC;
      int j = 0;
      for (; j + 2 * VB <= cc; j += 2 * VB)
        for (int r = 0; r < rows; r += MR)
          micro<MR, 2, KPc>(a + r * p.vtile, p.vtile, u + j, p.CoutP, KP, m + r * p.mtile + j, p.mtile);
      if (j < cc)  // one vector left
        for (int r = 0; r < rows; r += MR)
          micro<MR, 1, KPc>(a + r * p.vtile, p.vtile, u + j, p.CoutP, KP, m + r * p.mtile + j, p.mtile);
    }
  }

  // y[4 i + 2 j + K] of A^T m A, the 2^3 outputs, from the 64 positions at m (position pos at pos * ld):
  // output_1d along k, then along j, then along i, read straight from M, each position once, in 16
  // registers between the passes (the whole tile at once copied 64 vectors of M to the stack; one call
  // per output K of the k axis read the middle two positions of each row twice).
  template <int LD>  // ld, when LD > 0 (M's width CC a compile-time constant: the 64 loads' displacements immediates)
  static void output_tile(const float* m, int64_t ld_rt, B* y) {
    const int64_t ld = LD ? LD : ld_rt;
    B b[4][4];  // [i][2 j + K] after the k and j passes
    for (int i = 0; i < 4; ++i) {
      B a[4][2];  // [j][K]
      for (int j = 0; j < 4; ++j) {
        const float* r = m + (16 * i + 4 * j) * ld;
        const B row[4] = {B::load_aligned(r), B::load_aligned(r + ld), B::load_aligned(r + 2 * ld), B::load_aligned(r + 3 * ld)};
        output_1d(row, 1, a[j], 1);  // along k
      }
      for (int K = 0; K < 2; ++K) output_1d(&a[0][K], 2, &b[i][K], 2);  // along j
    }
    for (int jk = 0; jk < 4; ++jk) output_1d(&b[0][jk], 4, y + jk, 4);  // along i
  }

  // The residual's rows of the run from tile g (a line each), output channels cc0 .. cc0 + cc, into L2. It had
  // been read by demand loads, 2.7-2.8 ms of a 32 -> 32 64^3 forward (2 threads); prefetched into L1, with the
  // destination's rows for writing as well, 0-1 ms less (docs/kernels.md "Session 16: one per-thread scratch,
  // and the residual add"). The empty asm keeps the loop: GCC 12's dead-code pass removes a loop of nothing
  // but __builtin_prefetch once inlined (it had removed the destination prefetch that stood here).
  static void prefetch_residual(const Plan& p, int64_t g, int cc0, int cc) {
    const Tile c = tile_at(p, g);
    const int nz = std::min(2, p.OD - c.z), ny = std::min(2, p.OH - c.y);
    const int64_t plane = int64_t(p.OH) * p.OW, chan = p.OD * plane;
    const float* first = p.residual + int64_t(c.n) * p.Oc * chan + c.z * plane + int64_t(c.y) * p.OW + c.x;
    for (int o = cc0; o < std::min(cc0 + cc, p.Oc); ++o)
      for (int i = 0; i < nz; ++i)
        for (int j = 0; j < ny; ++j) {
          __builtin_prefetch(first + o * chan + i * plane + j * p.OW, 0, 2);
          asm volatile("");
        }
  }

  // dst <- A^T m A (+ bias) of the r <= kRunTiles tiles g .. g + r - 1 (rows t .. t + r - 1 of M), one
  // run along x of one tile row, output channels cc0 .. cc0 + cc. The 2 r output positions of a
  // destination row go out through 8 x 8 register transposes (positions x channels, transpose8.h),
  // masked at the grid's end, each row's halves one after the other; before, one scalar store (and
  // load, for +=) per element. CCc: M's width p.CC as a constant (0: at run time). At run time GCC kept
  // output_tile's 64 load offsets on the stack and in vector registers and spilled the transform's vectors
  // (perf, bf16 64 -> 64 16^3 N = 16: most of output_run's samples on those reloads): docs/kernels.md
  // "Session 18: the Winograd output transform with M's width a constant".
  template <int CCc>
  static void output_run(const Plan& p, int64_t g, int r, int t, const float* M, int cc0, int cc) {
    const int64_t ld = CCc ? CCc : p.CC, mtile = CCc ? int64_t(kPositions) * CCc + 16 : p.mtile;
    const Tile c = tile_at(p, g);
    const int nz = std::min(2, p.OD - c.z), ny = std::min(2, p.OH - c.y), cnt = std::min(2 * r, p.OW - c.x);
    const int64_t plane = int64_t(p.OH) * p.OW, chan = p.OD * plane;
    float* first = p.dst + int64_t(c.n) * p.Oc * chan + c.z * plane + int64_t(c.y) * p.OW + c.x;
    for (int v = 0; v < cc; v += VB) {
      const int oc0 = cc0 + v;
      if (oc0 >= p.Oc) break;  // padding channels
      alignas(64) float bias[VB] = {};
      if (p.bias) std::copy_n(p.bias + oc0, std::min(VB, p.Oc - oc0), bias);
      alignas(64) float out[4][2 * kRunTiles][VB];  // [i][j] row, x position, channel
      for (int e = 0; e < r; ++e) {
        B y[8];
        output_tile<CCc>(M + (t + e) * mtile + v, ld, y);
        for (int q = 0; q < 8; ++q) (y[q] + B::load_aligned(bias)).store_aligned(out[q / 2][2 * e + q % 2]);
      }
      if (r < kRunTiles)  // positions past the run: transposed into lanes never stored
        for (auto& row : out) std::fill(row[2 * r], row[2 * kRunTiles], 0.f);
      for (int o0 = 0; o0 < VB && oc0 + o0 < p.Oc; o0 += 8) {
        const int nch = std::min(8, p.Oc - oc0 - o0);
        for (int i = 0; i < nz; ++i)
          for (int j = 0; j < ny; ++j) {
            // [half][channel]: positions 8 h .. 8 h + 7. Fixed loop bounds (halves and channels past the
            // run skipped by branches) keep it in registers: with run-time bounds it lived on the stack
            __m256 rows[2][8];
            const bool two = cnt > 8;
            for (int h = 0; h < 2; ++h) {
              if (h == 1 && !two) break;
              for (int x = 0; x < 8; ++x) rows[h][x] = _mm256_load_ps(out[2 * i + j][8 * h + x] + o0);
              transpose8x8(rows[h]);  // rows[h][l]: channel oc0 + o0 + l
            }
            float* d = first + (oc0 + o0) * chan + i * plane + j * p.OW;
            for (int l = 0; l < 8; ++l) {
              if (l == nch) break;
              float* row = d + l * chan;
              const float* res = p.residual ? p.residual + (row - p.dst) : nullptr;  // the same element of res
              if (p.stream && cnt == 2 * kRunTiles && reinterpret_cast<uintptr_t>(row) % 64 == 0) {
                if (res) rows[0][l] = _mm256_add_ps(_mm256_loadu_ps(res), rows[0][l]);
                if (res) rows[1][l] = _mm256_add_ps(_mm256_loadu_ps(res + 8), rows[1][l]);
                _mm256_stream_ps(row, rows[0][l]);  // a whole line: no read for ownership
                _mm256_stream_ps(row + 8, rows[1][l]);
                continue;
              }
              store8(row, rows[0][l], std::min(cnt, 8), p.accumulate, res);  // both halves of a 64-byte row
              if (two) store8(row + 8, rows[1][l], cnt - 8, p.accumulate, res ? res + 8 : nullptr);
            }
          }
      }
    }
  }

  // d[0 .. n) (+)= res[0 .. n) + a[0 .. n) (res may be null), n <= 8
  static void store8(float* d, __m256 a, int n, bool accumulate, const float* res) {
    if (n >= 8) {
      if (res) a = _mm256_add_ps(_mm256_loadu_ps(res), a);
      if (accumulate) a = _mm256_add_ps(_mm256_loadu_ps(d), a);
      _mm256_storeu_ps(d, a);
    } else {
      const __m256i mask = _mm256_cmpgt_epi32(_mm256_set1_epi32(n), _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7));
      if (res) a = _mm256_add_ps(_mm256_maskload_ps(res, mask), a);
      if (accumulate) a = _mm256_add_ps(_mm256_maskload_ps(d, mask), a);
      _mm256_maskstore_ps(d, mask, a);
    }
  }

  static void run(const Plan& p) {
    const int64_t tiles = p.tiles(), blocks = (tiles + p.T - 1) / p.T;
    const profiler::Region region(CPI == 2 ? "conv3d.winograd_bf16" : "conv3d.winograd");
    // Each block has one owner: any schedule, same bits. Blocks run in (item, tile plane) order, each thread its
    // conv3d_detail::thread_share of them first (in order: its ring packs each plane once), then what is left of
    // the others' shares from their ends (share_queue.h).
    conv3d_detail::ShareQueue queue(blocks, omp_get_max_threads());
#pragma omp parallel firstprivate(region)
    {
      float* scratch = conv3d_detail::thread_scratch(p.scratch_floats());
      T* V = reinterpret_cast<T*>(scratch);  // 4-byte items
      float* M = scratch + p.T * p.vtile;
      Ring ring{M + p.T * p.mtile, M + p.T * p.mtile + kRingSlots * p.slot};
      queue.run([&](int64_t blk) { block(p, blk, V, M, ring); });
    }
  }

  // One block of T tiles: input transforms into V, then per pass the GEMMs into M and the output transforms.
  static void block(const Plan& p, int64_t blk, T* V, float* M, Ring& ring) {
    const int64_t tiles = p.tiles(), g0 = blk * p.T;
    const int nt = int(std::min<int64_t>(p.T, tiles - g0)), rows = (nt + MR - 1) / MR * MR;
    for (int t = 0, r; t < nt; t += r) {  // runs of tiles along x within one tile row
      r = std::min<int>(nt - t, p.TW - int((g0 + t) % p.TW));
      input_run(p, g0 + t, r, t, V, ring);
    }
    for (int t = nt; t < rows; ++t) zero_tile(p, t, V);
    for (int cc0 = 0; cc0 < p.CoutP; cc0 += p.CC) {
      const int cc = std::min(p.CC, p.CoutP - cc0);
      gemms(p, V, rows, cc0, cc, M);
      // runs of tiles along x within one tile row, each run's residual rows prefetched while the run before
      // it transforms
      const auto run_from = [&](int t) { return std::min({kRunTiles, nt - t, p.TW - int((g0 + t) % p.TW)}); };
      if (p.residual) prefetch_residual(p, g0, cc0, cc);
      for (int t = 0, r; t < nt; t += r) {
        r = run_from(t);
        if (p.residual && t + r < nt) prefetch_residual(p, g0 + t + r, cc0, cc);
        switch (p.CC) {  // M's width a constant, as V's position stride in gemms
          case 16: output_run<16>(p, g0 + t, r, t, M, cc0, cc); break;
          case 32: output_run<32>(p, g0 + t, r, t, M, cc0, cc); break;
          default: output_run<0>(p, g0 + t, r, t, M, cc0, cc);
        }
      }
    }
    if (p.stream) _mm_sfence();  // the block's non-temporal stores ordered before the region's end
  }
};

}  // namespace genudc::winograd_detail
