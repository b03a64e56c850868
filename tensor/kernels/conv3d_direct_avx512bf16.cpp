// The direct conv3d forward of conv3d_direct.h in bf16 (AVX512-BF16): 16 output positions in the lanes
// as the fp32 kernel, the input channels in pairs. x is rounded once into a zero-padded grid of pairs
// (N, ceil(Cin / 2), D + 2, H + 2, W + 2), item (x[2c], x[2c + 1]) at each position (the last pair's
// hi 0 at odd Cin), the weights into pairs (w[o][2c][k], w[o][2c + 1][k]); one vdpbf16ps of a source
// row vector and a broadcast weight pair adds 2 input channels x 16 positions of one output. A tile is
// R rows x 32 positions x all (<= 4) outputs (R = 4, or 2 at Cout = 4: 16-24 accumulators); per
// (channel pair, tap) 2R row loads, Cout broadcasts and 2R * Cout vdpbf16ps.
// Tasks are (item, band of kBand rows, slab of kSlab planes), planes outer inside a task, so the 3
// source planes of a band (kBand + 2 rows of every channel pair, 228 KiB at 32 channels and W = 64)
// stay in L2 from one output plane to the next: the fp32 kernel's (item, plane) tasks read whole planes,
// 1.7 MiB of padded source per output plane at 32 -> 3 64^3, each source plane three times from memory.
// Each output is summed by one task in a fixed order (channel pairs, then taps): the bits do not depend
// on the thread count.
#include <immintrin.h>
#include <omp.h>

#include <algorithm>
#include <cstring>

#include "bf16.h"
#include "bf16_avx512.h"
#include "conv3d_direct.h"
#include "conv3d_pack.h"
#include "tensor/profiler.h"

namespace genudc::conv3d_detail {

namespace {

constexpr int kVecs = 2, kLanes = 16, kTileW = kVecs * kLanes;  // a tile row: 32 positions
constexpr int kBand = 16, kSlab = 16;                               // a task: 16 rows x 16 planes

struct PaddedPairs {  // (N, CP, D + 2, H + 2, W + 2) pairs, zero borders, slack for the last tile's loads
  const uint32_t* data;
  int CP;
  int64_t row, plane, channel;  // items per padded row, plane, channel pair
};

PaddedPairs pad_pairs(const Conv3dShape& s, const float* x, Workspace& ws) {
  const int CP = (s.Cin + 1) / 2;
  const int64_t row = s.W + 2, plane = row * (s.H + 2), channel = plane * (s.D + 2);
  const int64_t planes = int64_t(s.N) * CP * (s.D + 2), slack = kTileW + kLanes;
  ws = Workspace(planes * plane + slack);
  uint32_t* p = reinterpret_cast<uint32_t*>(ws.data);
  std::memset(p + planes * plane, 0, slack * sizeof(uint32_t));
  const int64_t x_channel = int64_t(s.D) * s.H * s.W;
  const profiler::Region region("conv3d.pad");
#pragma omp parallel for schedule(static) firstprivate(region)
  for (int64_t q = 0; q < planes; ++q) {  // q = (n * CP + cp) * (D + 2) + zp
    uint32_t* d = p + q * plane;
    const int zp = int(q % (s.D + 2));
    if (zp == 0 || zp == s.D + 1) {
      std::memset(d, 0, plane * sizeof(uint32_t));
      continue;
    }
    const int64_t ncp = q / (s.D + 2);
    const int n = int(ncp / CP), c = int(ncp % CP) * 2;
    const float* lo = x + (int64_t(n) * s.Cin + c) * x_channel + int64_t(zp - 1) * s.H * s.W;
    const float* hi = c + 1 < s.Cin ? lo + x_channel : nullptr;
    std::memset(d, 0, row * sizeof(uint32_t));
    std::memset(d + (s.H + 1) * row, 0, row * sizeof(uint32_t));
    for (int y = 0; y < s.H; ++y) {
      uint32_t* r = d + (y + 1) * row;
      r[0] = 0, r[s.W + 1] = 0;
      const int64_t o = int64_t(y) * s.W;
      for (int i = 0; i < s.W; i += kLanes) {  // masked: a full vector would spill past this plane at W < 12
        const __mmask16 m = __mmask16(s.W - i >= kLanes ? 0xffffu : (1u << (s.W - i)) - 1u);
        _mm512_mask_storeu_epi32(r + 1 + i, m, bf16_pairs16(lo + o + i, hi ? hi + o + i : nullptr, m));
      }
    }
  }
  return {p, CP, row, plane, channel};
}

// One tile: output rows y .. y + R - 1 of plane z, positions x0 .. x0 + 31 (masked past W).
template <int OC, int R>
void tile(const Conv3dShape& s, const PaddedPairs& xp, const uint32_t* wp, const float* b, float* y_out, int n, int z,
          int y, int x0) {
  __m512 acc[OC][R][kVecs];
  for (int o = 0; o < OC; ++o)
    for (int r = 0; r < R; ++r)
      for (int v = 0; v < kVecs; ++v) acc[o][r][v] = _mm512_set1_ps(b ? b[o] : 0.f);
  const int64_t wo = int64_t(xp.CP) * 27;  // pairs per output channel of wp
  for (int cp = 0; cp < xp.CP; ++cp) {
    const uint32_t* xc = xp.data + (int64_t(n) * xp.CP + cp) * xp.channel + z * xp.plane + y * xp.row + x0;
    const uint32_t* wc = wp + int64_t(cp) * 27;
    for (int kd = 0; kd < 3; ++kd)
      for (int kh = 0; kh < 3; ++kh)
        for (int kw = 0; kw < 3; ++kw) {
          const int k = (kd * 3 + kh) * 3 + kw;
          const uint32_t* src = xc + kd * xp.plane + kh * xp.row + kw;  // padded: output (z, y, x) reads z + kd, ...
          __m512bh wv[OC];
          for (int o = 0; o < OC; ++o) wv[o] = reinterpret_cast<__m512bh>(_mm512_set1_epi32(int(wc[o * wo + k])));
          for (int r = 0; r < R; ++r)
            for (int v = 0; v < kVecs; ++v) {
              const __m512bh xv = reinterpret_cast<__m512bh>(_mm512_loadu_si512(src + r * xp.row + v * kLanes));
              for (int o = 0; o < OC; ++o) acc[o][r][v] = _mm512_dpbf16_ps(acc[o][r][v], xv, wv[o]);
            }
        }
  }
  const int64_t plane = int64_t(s.H) * s.W;
  for (int v = 0; v < kVecs; ++v) {
    const int cnt = std::min(kLanes, s.W - x0 - v * kLanes);
    if (cnt <= 0) break;
    const __mmask16 m = __mmask16(cnt == kLanes ? 0xffffu : (1u << cnt) - 1u);
    for (int o = 0; o < OC; ++o)
      for (int r = 0; r < R; ++r) {
        float* d = y_out + ((int64_t(n) * s.Cout + o) * s.D + z) * plane + int64_t(y + r) * s.W + x0 + v * kLanes;
        _mm512_mask_storeu_ps(d, m, acc[o][r][v]);
      }
  }
}

template <int OC>
void run(const Conv3dShape& s, const PaddedPairs& xp, const uint32_t* wp, const float* b, float* y) {
  constexpr int R = OC == 4 ? 2 : 4;
  static_assert(kBand % R == 0);
  const int bands = (s.H + kBand - 1) / kBand, slabs = (s.D + kSlab - 1) / kSlab;
  const int64_t tasks = int64_t(s.N) * bands * slabs;
  const profiler::Region region("conv3d.direct");
#pragma omp parallel for schedule(static) firstprivate(region)
  for (int64_t t = 0; t < tasks; ++t) {
    const int n = int(t / (int64_t(bands) * slabs)), band = int(t / slabs % bands), slab = int(t % slabs);
    const int y_end = std::min(s.H, (band + 1) * kBand), z_end = std::min(s.D, (slab + 1) * kSlab);
    for (int z = slab * kSlab; z < z_end; ++z)
      for (int yy = band * kBand; yy < y_end; yy += R)
        for (int x0 = 0; x0 < s.W; x0 += kTileW) {
          switch (std::min(R, y_end - yy)) {
            case 4: tile<OC, 4>(s, xp, wp, b, y, n, z, yy, x0); break;
            case 3: tile<OC, 3>(s, xp, wp, b, y, n, z, yy, x0); break;
            case 2: tile<OC, 2>(s, xp, wp, b, y, n, z, yy, x0); break;
            default: tile<OC, 1>(s, xp, wp, b, y, n, z, yy, x0); break;
          }
        }
  }
}

}  // namespace

void conv3d_direct_fwd_avx512bf16(const Conv3dShape& s, const float* x, const float* w, const float* b, float* y) {
  Workspace x_ws(0);
  const PaddedPairs xp = pad_pairs(s, x, x_ws);
  Workspace w_ws(int64_t(s.Cout) * xp.CP * 27);  // (Cout, CP, 27) pairs
  uint32_t* wp = reinterpret_cast<uint32_t*>(w_ws.data);
  for (int o = 0; o < s.Cout; ++o)
    for (int cp = 0; cp < xp.CP; ++cp)
      for (int k = 0; k < 27; ++k) {
        const float* wo = w + (int64_t(o) * s.Cin + 2 * cp) * 27 + k;
        wp[(int64_t(o) * xp.CP + cp) * 27 + k] = bf16_pair(wo[0], 2 * cp + 1 < s.Cin ? wo[27] : 0.f);
      }
  switch (s.Cout) {
    case 1: return run<1>(s, xp, wp, b, y);
    case 2: return run<2>(s, xp, wp, b, y);
    case 3: return run<3>(s, xp, wp, b, y);
    default: return run<4>(s, xp, wp, b, y);
  }
}

}  // namespace genudc::conv3d_detail
