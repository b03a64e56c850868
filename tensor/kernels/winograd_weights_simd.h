// The Winograd weight transform U = G g G^T (winograd_transform.h: weights_3d's sums) over the xsimd
// Arch, included by winograd_weights_avx512.cpp, _avx2.cpp and _avx512bf16.cpp (each with its own
// flags). Contract: winograd.h, WeightsJob. One item: a source channel i and one vector of destination
// channels o0 .. o0 + L - 1 (the lanes); its 16 or 8 kernels' 27 taps, 27 contiguous floats each, come
// in through 8 x 8 register transposes (before, 27 scalar moves per kernel), the transform runs on
// vectors in registers, and its 64 positions go out as 64 aligned vector stores. Figures:
// docs/kernels.md "Session 14: Winograd weight transforms".
#pragma once
#include <omp.h>

#include <algorithm>
#include <cstdint>
#include <xsimd/xsimd.hpp>

#include "tensor/profiler.h"
#include "transpose8.h"
#include "winograd.h"
#include "winograd_transform.h"

namespace genudc::winograd_detail {

template <class Arch>
struct WinogradWeights {
  using B = xsimd::batch<float, Arch>;
  static constexpr int L = int(B::size);

  // g[q] = tap q (kFlip: 26 - q) of kernel l in lane l, kernel l the 27 floats at k + l * stride, zero for
  // l >= lanes (read from kZeros): per 8 kernels, 8 x 8 transposes of their taps 0 .. 7, 8 .. 15, 16 .. 23
  // and 19 .. 26, the two halves of a 16-lane vector joined in registers (through memory, each 64-byte
  // load of two 32-byte stores missed the store forwarding).
  template <bool kFlip>
  static void taps(const float* k, int64_t stride, int lanes, B* g) {
    alignas(64) static const float kZeros[27] = {};
    const float* row[L];
    for (int l = 0; l < L; ++l) row[l] = l < lanes ? k + l * stride : kZeros;
    taps_from<kFlip, 0>(row, g);
    taps_from<kFlip, 8>(row, g);
    taps_from<kFlip, 16>(row, g);
    taps_from<kFlip, 19>(row, g);
  }
  template <bool kFlip, int q0>  // taps q0 .. q0 + 7 (19: the last three); compile-time indices throughout
  static void taps_from(const float* const* row, B* g) {
    __m256 r[L / 8][8];  // [half][x]: tap q0 + x of kernels 8 half .. 8 half + 7
    for (int h = 0; h < L / 8; ++h) {
      for (int l = 0; l < 8; ++l) r[h][l] = _mm256_loadu_ps(row[8 * h + l] + q0);
      transpose8x8(r[h]);
    }
#pragma GCC unroll 8
    for (int x = q0 == 19 ? 5 : 0; x < 8; ++x) {
      B v;
      if constexpr (L == 16)
        v = _mm512_insertf32x8(_mm512_castps256_ps512(r[0][x]), r[1][x], 1);
      else
        v = r[0][x];
      g[kFlip ? 26 - q0 - x : q0 + x] = v;
    }
  }

  // g <- the taps of the kernels from source channel i to destination channels o0 .. o0 + L - 1 (zeros
  // past Ci, Co, whose transform is +0)
  static void load_taps(const WeightsJob& j, int i, int o0, B* g) {
    const int lanes = i < j.Ci ? std::clamp(j.Co - o0, 0, L) : 0;
    // forward: w[o][i], kernels Cin * 27 floats apart; transposed: w[i][o] flipped, 27 apart
    if (j.transposed)
      taps<true>(j.w + (int64_t(i) * j.Co + o0) * 27, 27, lanes, g);
    else
      taps<false>(j.w + (int64_t(o0) * j.Ci + i) * 27, int64_t(j.Ci) * 27, lanes, g);
  }

  // output n of weights_1d (winograd_transform.h: the same sums) of g[0], g[1], g[2]
  static B weights_1d_at(const B* g, int n) {
    return n == 0 ? g[0] : n == 1 ? (g[0] + g[1] + g[2]) * 0.5f : n == 2 ? (g[0] - g[1] + g[2]) * 0.5f : g[2];
  }

  // put(pos * stride, u) for the 64 positions of G g G^T, u[c] that of the R kernels g[c]: weights_3d's sums
  // (along kw, then kh, then kd), one column (j, k) of 4 positions at a time in registers. Through weights_3d's
  // arrays (36 + 48 + 64 vectors) the stores held the transform back (Zen 4: one 64-byte store per two
  // cycles).
  template <int R, class Put>
  static void transform(const B (*g)[27], int64_t stride, Put put) {
#pragma GCC unroll 4
    for (int k = 0; k < 4; ++k) {
      const int64_t at_k = k * stride;
      B t1[R][9];  // [c][a][b]: output k along kw
      for (int c = 0; c < R; ++c)
#pragma GCC unroll 9
        for (int ab = 0; ab < 9; ++ab) t1[c][ab] = weights_1d_at(g[c] + 3 * ab, k);
#pragma GCC unroll 4
      for (int jj = 0; jj < 4; ++jj) {
        B u[4][R];  // [i][c]
        for (int c = 0; c < R; ++c) {
          const B t2[3] = {weights_1d_at(t1[c], jj), weights_1d_at(t1[c] + 3, jj), weights_1d_at(t1[c] + 6, jj)};
#pragma GCC unroll 4
          for (int i = 0; i < 4; ++i) u[i][c] = weights_1d_at(t2, i);  // along kd
        }
        int64_t at = at_k + jj * 4 * stride;
#pragma GCC unroll 4
        for (int i = 0; i < 4; ++i, at += 16 * stride) put(at, u[i]);
      }
    }
  }

  // v (aligned) <- a, non-temporally where kStream
  template <bool kStream>
  static void store(float* v, B a) {
    if constexpr (!kStream)
      a.store_aligned(v);
    else if constexpr (L == 16)
      _mm512_stream_ps(v, a);
    else
      _mm256_stream_ps(v, a);
  }

  // dst[pos * pos_stride + r * CoutP + o0 ..] <- finish(u) (4-byte items, one vector), u[c] position pos
  // of the transform of source channel R r + c to destination channels o0 .. o0 + L - 1, for the items
  // (r, o0). The forward runs o0 outer and r inner (each kernel row w[o] read in order), the transposed
  // one r outer (w[i] in order). Where positions are a multiple of 4 KiB apart (kFewTiles' layout
  // without the extra line), the 64 stores of an item fall into one L1 set and one DRAM bank: kGroup
  // items then go through the stack, stored position by position (adjacent lines for the transposed
  // one). Each thread's non-temporal stores fenced at its end.
  static constexpr int kGroup = 4;
  template <int R, bool kStream, class Finish>
  static void run(const WeightsJob& j, Finish finish, float* dst) {
    const int rows = j.CinP / R, cols = j.CoutP / L;
    const int outer = j.transposed ? rows : cols, inner = j.transposed ? cols : rows;
    const bool grouped = j.pos_stride % 1024 == 0;
    const int G = grouped ? kGroup : 1, groups = (inner + G - 1) / G;
    const profiler::Region region("conv3d.winograd_weights");
    const WeightsJob job = j;  // a local: the vector stores may alias anything behind a reference
#pragma omp parallel firstprivate(region)
    {
#pragma omp for collapse(2) schedule(static) nowait
      for (int a = 0; a < outer; ++a)
        for (int bg = 0; bg < groups; ++bg) {
          alignas(64) B staged[kGroup][kPositions];
          const int n = std::min(G, inner - bg * G);
          for (int e = 0; e < n; ++e) {
            const int b = bg * G + e;
            const int r = job.transposed ? a : b, o0 = (job.transposed ? b : a) * L;
            float* d = dst + int64_t(r) * job.CoutP + o0;
            B g[R][27];
            for (int c = 0; c < R; ++c) load_taps(job, R * r + c, o0, g[c]);
            if (grouped)
              transform<R>(g, 1, [&](int64_t pos, const B* u) { staged[e][pos] = finish(u); });
            else
              transform<R>(g, job.pos_stride, [&](int64_t at, const B* u) { store<kStream>(d + at, finish(u)); });
          }
          if (grouped)
            for (int pos = 0; pos < kPositions; ++pos)
              for (int e = 0; e < n; ++e) {
                const int b = bg * G + e;
                const int r = job.transposed ? a : b, o0 = (job.transposed ? b : a) * L;
                store<kStream>(dst + pos * job.pos_stride + int64_t(r) * job.CoutP + o0, staged[e][pos]);
              }
        }
      _mm_sfence();
    }
  }

  // The fp32 transform of a call (winograd_weights_avx512.cpp, _avx2.cpp).
  static void run_fp32(const WeightsJob& j, float* u) {
    const auto finish = [](const B* t) { return t[0]; };
    if (j.stream)
      run<1, true>(j, finish, u);
    else
      run<1, false>(j, finish, u);
  }
};

}  // namespace genudc::winograd_detail
