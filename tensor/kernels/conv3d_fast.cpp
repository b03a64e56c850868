// conv3d dispatcher: repacks NCDHW into channel-blocked buffers, packs the weights once per call and
// runs the SIMD drivers (conv3d_simd.h) for the best ISA; shapes no fast kernel accepts go to the
// reference (conv3d_ref.cpp). Workspace comes from the caching allocator (Tensor::empty).
#include <immintrin.h>
#include <omp.h>

#include <algorithm>
#include <cstring>

#include "conv3d.h"
#include "conv3d_plan.h"
#include "gemm.h"
#include "tensor/cpu.h"
#include "tensor/profiler.h"
#include "tensor/tensor.h"

namespace genudc {

using conv3d_detail::BlockedGrid;
using conv3d_detail::GatherPlan;
using conv3d_detail::WgradPlan;

namespace {

// Floats read past the last row by the final tile of a gather (UR <= 16 positions, stride <= 2).
constexpr int64_t kSlackFloats = (16 * 2 + 4) * 16;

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

struct Workspace {  // a caching-allocator buffer and an aligned pointer into it
  Tensor t;
  float* data = nullptr;
  explicit Workspace(int64_t floats) : t(Tensor::empty(Shape{std::max<int64_t>(floats, 1)})), data(t.data()) {}
};

// src: (N, C, D, H, W) NCDHW  ->  grid (N, ceil(C / CBW), D + 2M, H + 2M, W + 2M, CBW), zero margins
// and channel tails, plus kSlackFloats zeros at the end.
BlockedGrid pack_grid(const float* src, int N, int C, int D, int H, int W, int CBW, int M, Workspace& ws) {
  BlockedGrid g;
  g.N = N, g.CBW = CBW, g.NB = (C + CBW - 1) / CBW, g.Z = D + 2 * M, g.Y = H + 2 * M, g.X = W + 2 * M;
  ws = Workspace(g.batch() * N + kSlackFloats);
  g.data = ws.data;
  const int64_t plane = int64_t(g.Y) * g.X * CBW;
  std::memset(g.data + g.batch() * N, 0, kSlackFloats * sizeof(float));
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

// wp: (OB, SB, K^3, CBW, VB) with wp[ob][sb][k][c][o] = w[out = ob*VB + o][in = sb*CBW + c][k] (forward)
// or w[in][out][k] (transposed: backward-data, whose outputs are the forward's input channels).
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

void run_gather(const Conv3dShape& s, bool avx512, const float* src, bool transposed, const float* w,
                const float* bias, float* dst) {
  const int VB = conv3d_detail::vector_floats(avx512);
  const int n_in = transposed ? s.Cout : s.Cin, n_out = transposed ? s.Cin : s.Cout;
  const int CBW = std::min(n_in, VB);
  GatherPlan p;
  Workspace src_ws(0);
  if (transposed)  // src = gy (N, Cout, OD, OH, OW) with K - 1 zero cells per side
    p.src = pack_grid(src, s.N, s.Cout, s.OD(), s.OH(), s.OW(), CBW, s.K - 1, src_ws);
  else
    p.src = pack_grid(src, s.N, s.Cin, s.D, s.H, s.W, CBW, s.pad, src_ws);
  p.OB = (n_out + VB - 1) / VB, p.K = s.K, p.stride = s.stride, p.pad = s.pad;
  p.margin = transposed ? s.K - 1 : s.pad, p.transposed = transposed;
  Workspace w_ws(int64_t(p.OB) * p.src.NB * s.K * s.K * s.K * CBW * VB);
  pack_weights(s, w, transposed, VB, CBW, p.OB, p.src.NB, w_ws.data);
  p.w = w_ws.data;
  p.dst = dst, p.Oc = n_out, p.bias = bias, p.accumulate = transposed;
  p.DZ = transposed ? s.D : s.OD(), p.DY = transposed ? s.H : s.OH(), p.DX = transposed ? s.W : s.OW();
  p.rowbuf_floats = conv3d_detail::gather_row_floats(avx512, p.DX);
  Workspace row_ws(p.rowbuf_floats * omp_get_max_threads());
  p.rowbuf = row_ws.data;
  if (avx512)
    conv3d_detail::conv3d_gather_avx512(p);
  else
    conv3d_detail::conv3d_gather_avx2(p);
}

// 1x1x1, stride 1, no padding: per batch item a GEMM over (channels, voxels), no repacking.
bool is_pointwise(const Conv3dShape& s) { return s.K == 1 && s.stride == 1 && s.pad == 0; }

// y_n (Cout, S) = w (Cout, Cin) @ x_n (Cin, S) + b
void pointwise_fwd(Isa isa, const Conv3dShape& s, const float* x, const float* w, const float* b, float* y) {
  const int64_t S = int64_t(s.D) * s.H * s.W;
  for (int n = 0; n < s.N; ++n) {
    float* yn = y + n * s.Cout * S;
    if (b) {
      for (int oc = 0; oc < s.Cout; ++oc) std::fill(yn + oc * S, yn + (oc + 1) * S, b[oc]);
    }
    gemm_simd(isa, false, false, s.Cout, S, s.Cin, 1.f, w, s.Cin, x + n * s.Cin * S, S, b ? 1.f : 0.f, yn, S);
  }
}

// gx_n (Cin, S) += w^T @ gy_n (Cout, S)
void pointwise_bwd_data(Isa isa, const Conv3dShape& s, const float* gy, const float* w, float* gx) {
  const int64_t S = int64_t(s.D) * s.H * s.W;
  for (int n = 0; n < s.N; ++n)
    gemm_simd(isa, true, false, s.Cin, S, s.Cout, 1.f, w, s.Cin, gy + n * s.Cout * S, S, 1.f, gx + n * s.Cin * S, S);
}

// gw (Cout, Cin) += sum_n gy_n (Cout, S) @ x_n^T
void pointwise_bwd_weights(Isa isa, const Conv3dShape& s, const float* x, const float* gy, float* gw) {
  const int64_t S = int64_t(s.D) * s.H * s.W;
  for (int n = 0; n < s.N; ++n)
    gemm_simd(isa, false, true, s.Cout, s.Cin, S, 1.f, gy + n * s.Cout * S, S, x + n * s.Cin * S, S, 1.f, gw, s.Cin);
}

// Backward-weights through the channel-blocked layout (every shape but the pointwise one).
void wgrad_blocked(bool avx512, const Conv3dShape& s, const float* x, const float* gy, float* gw) {
  const int VB = conv3d_detail::vector_floats(avx512), NOC = conv3d_detail::kWgradNoc;
  const int OD = s.OD(), OH = s.OH(), OW = s.OW(), KK = s.K * s.K * s.K;
  WgradPlan p;
  Workspace x_ws(0), gy_ws(0);
  p.x = pack_grid(x, s.N, s.Cin, s.D, s.H, s.W, std::min(s.Cin, VB), s.pad, x_ws);
  p.gy = pack_grid(gy, s.N, s.Cout, OD, OH, OW, VB, 0, gy_ws);
  p.K = s.K, p.stride = s.stride;
  const int OB = p.gy.NB, groups = (OB + NOC - 1) / NOC, CBW = p.x.CBW;
  // Enough tasks for any thread count here; fixed by the shape alone, so the summation order (and
  // the result) does not depend on the number of threads.
  const int64_t rows = int64_t(s.N) * OD * OH, base = int64_t(groups) * p.x.NB;
  p.chunks = int(std::min<int64_t>(rows, std::max<int64_t>(1, (16 + base - 1) / base)));
  const int64_t part_task = int64_t(KK) * CBW * NOC * VB, tasks = base * p.chunks;
  Workspace part_ws(part_task * tasks);
  p.part = part_ws.data;
  std::memset(p.part, 0, part_task * tasks * sizeof(float));
  if (avx512)
    conv3d_detail::conv3d_wgrad_avx512(p);
  else
    conv3d_detail::conv3d_wgrad_avx2(p);
  // gw[oc][ic][k] += sum over chunks of part[(group, ib, chunk)][k][c][b * VB + o]
  const profiler::Region region("conv3d.wgrad_sum");
#pragma omp parallel for schedule(static) firstprivate(region)
  for (int oc = 0; oc < s.Cout; ++oc) {
    const int ob = oc / VB, o = oc % VB, g = ob / NOC, b = ob % NOC;
    const int nob = std::min(NOC, OB - g * NOC);
    for (int ic = 0; ic < s.Cin; ++ic) {
      const int ib = ic / CBW, c = ic % CBW;
      for (int k = 0; k < KK; ++k) {
        float acc = 0.f;
        for (int ch = 0; ch < p.chunks; ++ch) {
          const int64_t t = (int64_t(g) * p.x.NB + ib) * p.chunks + ch;
          acc += p.part[t * part_task + (int64_t(k) * CBW + c) * nob * VB + b * VB + o];
        }
        gw[(int64_t(oc) * s.Cin + ic) * KK + k] += acc;
      }
    }
  }
}

// gb (Cout) += sum over n and positions of gy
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
}  // namespace

bool conv3d_fwd_simd(Isa isa, const Conv3dShape& s, const float* x, const float* w, const float* b, float* y) {
  if (!simd_accepts(s)) return false;
  if (is_pointwise(s))
    pointwise_fwd(isa, s, x, w, b, y);
  else
    run_gather(s, isa == Isa::avx512, x, false, w, b, y);
  return true;
}

bool conv3d_bwd_data_simd(Isa isa, const Conv3dShape& s, const float* gy, const float* w, float* gx) {
  if (!simd_accepts(s)) return false;
  if (is_pointwise(s))
    pointwise_bwd_data(isa, s, gy, w, gx);
  else
    run_gather(s, isa == Isa::avx512, gy, true, w, nullptr, gx);
  return true;
}

bool conv3d_bwd_weights_simd(Isa isa, const Conv3dShape& s, const float* x, const float* gy, float* gw, float* gb) {
  if (!simd_accepts(s)) return false;
  if (is_pointwise(s)) {
    pointwise_bwd_weights(isa, s, x, gy, gw);
  } else {
    wgrad_blocked(isa == Isa::avx512, s, x, gy, gw);
  }
  if (gb) add_bias_grad(s, gy, gb);
  return true;
}

// The ordered list: the SIMD kernel for the best ISA if it accepts the shape, else the reference.
// Each public entry point runs small shapes on one thread (SerialIfSmall, tensor/cpu.h).
void conv3d_fwd(const Conv3dShape& s, const float* x, const float* w, const float* b, float* y) {
  const SerialIfSmall serial(s.flops());
  if (!conv3d_fwd_simd(best_isa(), s, x, w, b, y)) conv3d_fwd_ref<float>(s, x, w, b, y);
}
void conv3d_bwd_data(const Conv3dShape& s, const float* gy, const float* w, float* gx) {
  const SerialIfSmall serial(s.flops());
  if (!conv3d_bwd_data_simd(best_isa(), s, gy, w, gx)) conv3d_bwd_data_ref<float>(s, gy, w, gx);
}
void conv3d_bwd_weights(const Conv3dShape& s, const float* x, const float* gy, float* gw, float* gb) {
  const SerialIfSmall serial(s.flops());
  if (!conv3d_bwd_weights_simd(best_isa(), s, x, gy, gw, gb)) conv3d_bwd_weights_ref<float>(s, x, gy, gw, gb);
}

}  // namespace genudc
