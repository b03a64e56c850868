// The conv3d repacking shared by the fp32 and bf16 dispatchers (conv3d_pack.h): NCDHW -> channel-
// blocked rows through 8x8 register transposes, the weight packing, the bias gradient.
#include "conv3d_pack.h"

#include <immintrin.h>

namespace genudc::conv3d_detail {

bool simd_accepts(const Conv3dShape& s) {
  return s.N > 0 && s.Cin > 0 && s.Cout > 0 && (s.K == 1 || s.K == 3) && (s.stride == 1 || s.stride == 2) &&
         (s.pad == 0 || s.pad == 1) && s.OD() > 0 && s.OH() > 0 && s.OW() > 0;
}

namespace {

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
      const __m256 t0 = _mm256_unpacklo_ps(r[0], r[1]), t1 = _mm256_unpackhi_ps(r[0], r[1]);
      const __m256 t2 = _mm256_unpacklo_ps(r[2], r[3]), t3 = _mm256_unpackhi_ps(r[2], r[3]);
      const __m256 t4 = _mm256_unpacklo_ps(r[4], r[5]), t5 = _mm256_unpackhi_ps(r[4], r[5]);
      const __m256 t6 = _mm256_unpacklo_ps(r[6], r[7]), t7 = _mm256_unpackhi_ps(r[6], r[7]);
      const __m256 u0 = _mm256_shuffle_ps(t0, t2, 0x44), u1 = _mm256_shuffle_ps(t0, t2, 0xEE);
      const __m256 u2 = _mm256_shuffle_ps(t1, t3, 0x44), u3 = _mm256_shuffle_ps(t1, t3, 0xEE);
      const __m256 u4 = _mm256_shuffle_ps(t4, t6, 0x44), u5 = _mm256_shuffle_ps(t4, t6, 0xEE);
      const __m256 u6 = _mm256_shuffle_ps(t5, t7, 0x44), u7 = _mm256_shuffle_ps(t5, t7, 0xEE);
      // column x + k of the 8 channels: u_k's low half with u_{k+4}'s low half, etc.
      float* dx = d + int64_t(x) * CBW + c0;
      _mm256_storeu_ps(dx + 0 * CBW, _mm256_permute2f128_ps(u0, u4, 0x20));
      _mm256_storeu_ps(dx + 1 * CBW, _mm256_permute2f128_ps(u1, u5, 0x20));
      _mm256_storeu_ps(dx + 2 * CBW, _mm256_permute2f128_ps(u2, u6, 0x20));
      _mm256_storeu_ps(dx + 3 * CBW, _mm256_permute2f128_ps(u3, u7, 0x20));
      _mm256_storeu_ps(dx + 4 * CBW, _mm256_permute2f128_ps(u0, u4, 0x31));
      _mm256_storeu_ps(dx + 5 * CBW, _mm256_permute2f128_ps(u1, u5, 0x31));
      _mm256_storeu_ps(dx + 6 * CBW, _mm256_permute2f128_ps(u2, u6, 0x31));
      _mm256_storeu_ps(dx + 7 * CBW, _mm256_permute2f128_ps(u3, u7, 0x31));
    }
    for (; x < W; ++x)
      for (int c = 0; c < 8; ++c) d[int64_t(x) * CBW + c0 + c] = sc[c * cs + x];
  }
  for (int x = 0; x < W; ++x)
    for (int c = c0; c < cnt; ++c) d[int64_t(x) * CBW + c] = s[c * cs + x];
}

}  // namespace

BlockedGrid pack_grid(const float* src, int N, int C, int D, int H, int W, int CBW, int M, Workspace& ws) {
  BlockedGrid g;
  g.N = N, g.CBW = CBW, g.NB = (C + CBW - 1) / CBW, g.Z = D + 2 * M, g.Y = H + 2 * M, g.X = W + 2 * M;
  ws = Workspace(g.batch() * N + kSlackItems);
  g.data = ws.data;
  const int64_t plane = int64_t(g.Y) * g.X * CBW;
  std::memset(g.data + g.batch() * N, 0, kSlackItems * sizeof(float));
  const profiler::Region region("conv3d.pack_grid");
#pragma omp parallel for collapse(3) schedule(guided) firstprivate(region)
  for (int n = 0; n < N; ++n)
    for (int nb = 0; nb < g.NB; ++nb)
      for (int z = 0; z < g.Z; ++z) {
        float* dz = g.data + n * g.batch() + nb * g.block() + z * plane;
        const int cnt = std::min(CBW, C - nb * CBW);  // real channels in this block
        if (z < M || z >= D + M || cnt < CBW) {  // margin plane, or a channel tail to zero
          std::memset(dz, 0, plane * sizeof(float));
          if (z < M || z >= D + M) continue;
        } else if (M > 0) {  // zero only the margins the copy below leaves
          const int64_t row = int64_t(g.X) * CBW;
          std::memset(dz, 0, M * row * sizeof(float));
          std::memset(dz + (H + M) * row, 0, M * row * sizeof(float));
          for (int y = M; y < H + M; ++y) {
            std::memset(dz + y * row, 0, int64_t(M) * CBW * sizeof(float));
            std::memset(dz + y * row + int64_t(W + M) * CBW, 0, int64_t(M) * CBW * sizeof(float));
          }
        }
        for (int y = M; y < H + M; ++y) {
          const float* s = src + (((int64_t(n) * C + nb * CBW) * D + (z - M)) * H + (y - M)) * W;
          const int64_t cs = int64_t(D) * H * W;  // channel stride of the source
          transpose_row(s, cs, W, cnt, CBW, dz + (int64_t(y) * g.X + M) * CBW);
        }
      }
  return g;
}

BlockedGrid pack_gather_src(const Conv3dShape& s, const float* src, bool transposed, int CBW, Workspace& ws) {
  if (transposed) return pack_grid(src, s.N, s.Cout, s.OD(), s.OH(), s.OW(), CBW, s.K - 1, ws);
  return pack_grid(src, s.N, s.Cin, s.D, s.H, s.W, CBW, s.pad, ws);
}

void pack_weights(const Conv3dShape& s, const float* w, bool transposed, int VB, int CBW, int OB, int SB,
                  float* wp) {
  const int KK = s.K * s.K * s.K;
  const int n_out = transposed ? s.Cin : s.Cout, n_in = transposed ? s.Cout : s.Cin;
  const profiler::Region region("conv3d.pack_weights");
#pragma omp parallel for collapse(2) schedule(static) firstprivate(region)
  for (int ob = 0; ob < OB; ++ob)
    for (int sb = 0; sb < SB; ++sb)
      for (int k = 0; k < KK; ++k)
        for (int c = 0; c < CBW; ++c)
          for (int o = 0; o < VB; ++o) {
            const int out = ob * VB + o, in = sb * CBW + c;
            float v = 0.f;
            if (out < n_out && in < n_in) {
              const int oc = transposed ? in : out, ic = transposed ? out : in;
              v = w[(int64_t(oc) * s.Cin + ic) * KK + k];
            }
            wp[(((int64_t(ob) * SB + sb) * KK + k) * CBW + c) * VB + o] = v;
          }
}

void add_bias_grad(const Conv3dShape& s, const float* gy, float* gb) {
  const int64_t OS = int64_t(s.OD()) * s.OH() * s.OW();
  const profiler::Region region("conv3d.bias_grad");
#pragma omp parallel for schedule(static) firstprivate(region)
  for (int oc = 0; oc < s.Cout; ++oc) {
    double acc = 0.0;
    for (int n = 0; n < s.N; ++n) {
      const float* g = gy + (int64_t(n) * s.Cout + oc) * OS;
      float part = 0.f;
      for (int64_t i = 0; i < OS; ++i) part += g[i];
      acc += part;
    }
    gb[oc] += float(acc);
  }
}

}  // namespace genudc::conv3d_detail
