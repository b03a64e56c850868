// The direct conv3d forward of conv3d_direct.h on AVX-512: x is copied once into a zero-padded NCDHW
// buffer (the borders need no tests), then each tile of 2 output rows x 32 positions x all (<= 4)
// output channels sums its Cin x 27 taps in registers: per tap, 4 unaligned row loads of the padded
// source, Cout weight broadcasts and 4 * Cout multiply-adds. (Loading the 4 rows of a tile's 3 kh taps
// once instead, 8 loads per 12 Cout multiply-adds, was 1.4x slower at 16 -> 3 32^3.) Each output is summed by one thread in a
// fixed order (channels, then taps), so the result does not depend on the thread count.
#include <immintrin.h>
#include <omp.h>

#include <algorithm>
#include <cstring>

#include "conv3d_direct.h"
#include "conv3d_pack.h"

namespace genudc::conv3d_detail {

namespace {

constexpr int kRows = 2, kVecs = 2, kLanes = 16;  // a tile: kRows rows x kVecs * kLanes positions

struct Padded {  // (N, C, D + 2, H + 2, W + 2), zero borders, slack for the last tile's loads
  const float* data;
  int64_t row, plane, channel;  // floats per padded row, plane, channel
};

// up = 2: x is (N, Cin, D / 2, H / 2, W / 2), padded as its nearest 2x upsampling.
Padded pad_source(const Conv3dShape& s, const float* x, int up, Workspace& ws) {
  const int64_t row = s.W + 2, plane = row * (s.H + 2), channel = plane * (s.D + 2);
  const int64_t planes = int64_t(s.N) * s.Cin * (s.D + 2);
  ws = Workspace(planes * plane + 2 * kVecs * kLanes);
  float* p = ws.data;
  std::memset(p + planes * plane, 0, 2 * kVecs * kLanes * sizeof(float));
  const profiler::Region region("conv3d.pad");
#pragma omp parallel for schedule(static) firstprivate(region)
  for (int64_t q = 0; q < planes; ++q) {  // q = (n * Cin + c) * (D + 2) + zp
    float* d = p + q * plane;
    const int zp = int(q % (s.D + 2));
    if (zp == 0 || zp == s.D + 1) {
      std::memset(d, 0, plane * sizeof(float));
      continue;
    }
    std::memset(d, 0, row * sizeof(float));
    std::memset(d + (s.H + 1) * row, 0, row * sizeof(float));
    const int SD = s.D / up, SH = s.H / up, SW = s.W / up;  // source extents
    const float* src = x + ((q / (s.D + 2)) * SD + (zp - 1) / up) * int64_t(SH) * SW;
    for (int y = 0; y < s.H; ++y) {
      float* r = d + (y + 1) * row;
      const float* sr = src + int64_t(y / up) * SW;
      r[0] = 0.f, r[s.W + 1] = 0.f;
      if (up == 1)
        std::memcpy(r + 1, sr, s.W * sizeof(float));
      else
        for (int i = 0; i < s.W; ++i) r[1 + i] = sr[i / 2];
    }
  }
  return {p, row, plane, channel};
}

// One tile: output rows y .. y + R - 1 of plane z, positions x0 .. x0 + 31 (masked past W).
template <int OC, int R>
void tile(const Conv3dShape& s, const Padded& xp, const float* w, const float* b, float* y_out, int n, int z,
          int y, int x0) {
  __m512 acc[OC][R][kVecs];
  for (int o = 0; o < OC; ++o)
    for (int r = 0; r < R; ++r)
      for (int v = 0; v < kVecs; ++v) acc[o][r][v] = _mm512_set1_ps(b ? b[o] : 0.f);
  const int64_t wo = int64_t(s.Cin) * 27;  // floats per output channel of w
  for (int c = 0; c < s.Cin; ++c) {
    const float* xc = xp.data + (int64_t(n) * s.Cin + c) * xp.channel + z * xp.plane + y * xp.row + x0;
    const float* wc = w + int64_t(c) * 27;
    for (int kd = 0; kd < 3; ++kd)
      for (int kh = 0; kh < 3; ++kh)
        for (int kw = 0; kw < 3; ++kw) {
          const int k = (kd * 3 + kh) * 3 + kw;
          const float* src = xc + kd * xp.plane + kh * xp.row + kw;  // padded: output (z, y, x) reads z + kd, ...
          __m512 xv[R][kVecs];
          for (int r = 0; r < R; ++r)
            for (int v = 0; v < kVecs; ++v) xv[r][v] = _mm512_loadu_ps(src + r * xp.row + v * kLanes);
          for (int o = 0; o < OC; ++o) {
            const __m512 wv = _mm512_set1_ps(wc[o * wo + k]);
            for (int r = 0; r < R; ++r)
              for (int v = 0; v < kVecs; ++v) acc[o][r][v] = _mm512_fmadd_ps(xv[r][v], wv, acc[o][r][v]);
          }
        }
  }
  const int64_t plane = int64_t(s.H) * s.W;
  for (int v = 0; v < kVecs; ++v) {
    const int cnt = std::min(kLanes, s.W - x0 - v * kLanes);
    if (cnt <= 0) break;
    const __mmask16 m = __mmask16((1u << cnt) - 1u);
    for (int o = 0; o < OC; ++o)
      for (int r = 0; r < R; ++r) {
        float* d = y_out + ((int64_t(n) * s.Cout + o) * s.D + z) * plane + int64_t(y + r) * s.W + x0 + v * kLanes;
        _mm512_mask_storeu_ps(d, m, acc[o][r][v]);
      }
  }
}

template <int OC>
void run(const Conv3dShape& s, const Padded& xp, const float* w, const float* b, float* y) {
  const profiler::Region region("conv3d.direct");
#pragma omp parallel for collapse(2) schedule(static) firstprivate(region)
  for (int n = 0; n < s.N; ++n)
    for (int z = 0; z < s.D; ++z)
      for (int yy = 0; yy < s.H; yy += kRows)
        for (int x0 = 0; x0 < s.W; x0 += kVecs * kLanes) {
          if (yy + kRows <= s.H)
            tile<OC, kRows>(s, xp, w, b, y, n, z, yy, x0);
          else
            tile<OC, 1>(s, xp, w, b, y, n, z, yy, x0);
        }
}

}  // namespace

void conv3d_direct_fwd_avx512(const Conv3dShape& s, const float* x, const float* w, const float* b, float* y, int up) {
  Workspace ws(0);
  const Padded xp = pad_source(s, x, up, ws);
  switch (s.Cout) {
    case 1: return run<1>(s, xp, w, b, y);
    case 2: return run<2>(s, xp, w, b, y);
    case 3: return run<3>(s, xp, w, b, y);
    default: return run<4>(s, xp, w, b, y);
  }
}

}  // namespace genudc::conv3d_detail
