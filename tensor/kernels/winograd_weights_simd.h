// The Winograd weight transform U = G g G^T (winograd_transform.h: weights_3d) over the xsimd Arch,
// included by winograd_weights_avx512.cpp and winograd_weights_avx2.cpp (each with its own flags). Contract: winograd.h,
// WeightsJob. One item: a source channel i and one vector of destination channels o0 .. o0 + L - 1 (the
// lanes); its 16 or 8 kernels' 27 taps, 27 contiguous floats each, come in through 8 x 8 register
// transposes (before, 27 scalar moves per kernel), the transform runs on vectors, and its 64
// positions go out as 64 aligned vector stores.
#pragma once
#include <omp.h>

#include <algorithm>
#include <cstdint>
#include <utility>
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

  // g[q] = tap q (flip: 26 - q) of kernel l in lane l, kernel l the 27 floats at k + l * stride, zero for
  // l >= lanes: per 8 kernels, 8 x 8 transposes of their taps 0 .. 7, 8 .. 15, 16 .. 23 and 19 .. 26, the
  // two halves of a 16-lane vector joined in registers (through memory, each 64-byte load of two 32-byte
  // stores missed the store forwarding).
  static void taps(const float* k, int64_t stride, int lanes, bool flip, B* g) {
    for (const int q0 : {0, 8, 16, 19}) {
      __m256 r[L / 8][8];  // [half][x]: tap q0 + x of kernels 8 half .. 8 half + 7
      for (int h = 0; h < L / 8; ++h) {
        for (int l = 0; l < 8; ++l)
          r[h][l] = 8 * h + l < lanes ? _mm256_loadu_ps(k + (8 * h + l) * stride + q0) : _mm256_setzero_ps();
        transpose8x8(r[h]);
      }
      for (int x = q0 == 19 ? 5 : 0; x < 8; ++x) {
        B v;
        if constexpr (L == 16)
          v = _mm512_insertf32x8(_mm512_castps256_ps512(r[0][x]), r[1][x], 1);
        else
          v = r[0][x];
        g[flip ? 26 - q0 - x : q0 + x] = v;
      }
    }
  }

  // u[pos] = (G g G^T)[pos] of the item's kernels (zero past Ci, Co).
  static void item(const WeightsJob& j, int i, int o0, B* u) {
    const int lanes = i < j.Ci ? std::clamp(j.Co - o0, 0, L) : 0;
    if (lanes == 0) {  // a padding row or column block
      std::fill(u, u + kPositions, B(0.f));
      return;
    }
    // forward: w[o][i], kernels Cin * 27 floats apart; transposed: w[i][o] flipped, 27 apart
    const float* k = j.w + (j.transposed ? int64_t(i) * j.Co + o0 : int64_t(o0) * j.Ci + i) * 27;
    B g[27];
    taps(k, j.transposed ? 27 : int64_t(j.Ci) * 27, lanes, j.transposed, g);
    weights_3d(g, u);
  }

  // v[pos] (aligned) <- a, non-temporally where stream
  static void store(float* v, B a, bool stream) {
    if (!stream)
      a.store_aligned(v);
    else if constexpr (L == 16)
      _mm512_stream_ps(v, a);
    else
      _mm256_stream_ps(v, a);
  }

  // put(r, o0, pos, t) for the items of R source channels R r .. R r + R - 1 and destination channels
  // o0 .. o0 + L - 1, t[c][pos] the transform of channel R r + c. The forward runs o0 outer and r inner
  // (each kernel row w[o] read in order), the transposed one r outer (w[i] in order). Items go in groups
  // of kGroupBytes (consecutive along the inner loop), each group's transforms then stored position by
  // position; each thread's non-temporal stores fenced at its end.
  static constexpr int kGroupBytes = 32 * 1024;
  template <int R, class Put>
  static void run(const WeightsJob& j, Put put) {
    constexpr int G = std::max<int>(1, kGroupBytes / int(R * kPositions * sizeof(B)));
    const int rows = j.CinP / R, cols = j.CoutP / L;
    const int outer = j.transposed ? rows : cols, inner = j.transposed ? cols : rows, groups = (inner + G - 1) / G;
    const auto channels = [&](int a, int b) { return j.transposed ? std::pair(a, b * L) : std::pair(b, a * L); };
    const profiler::Region region("conv3d.winograd_weights");
#pragma omp parallel firstprivate(region)
    {
#pragma omp for collapse(2) schedule(static) nowait
      for (int a = 0; a < outer; ++a)
        for (int bg = 0; bg < groups; ++bg) {
          B t[G][R][kPositions];
          const int b0 = bg * G, n = std::min(G, inner - b0);
          for (int e = 0; e < n; ++e) {
            const auto [r, o0] = channels(a, b0 + e);
            for (int c = 0; c < R; ++c) item(j, R * r + c, o0, t[e][c]);
          }
          for (int pos = 0; pos < kPositions; ++pos)
            for (int e = 0; e < n; ++e) {
              const auto [r, o0] = channels(a, b0 + e);
              put(r, o0, pos, t[e]);
            }
        }
      _mm_sfence();
    }
  }
};

}  // namespace genudc::winograd_detail
