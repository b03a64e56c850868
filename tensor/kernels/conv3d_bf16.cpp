// conv3d in bf16 (operands rounded to bf16, fp32 accumulation, fp32 output) on AVX512-BF16: the
// dispatcher (baseline flags). It repacks like the fp32 one (conv3d_pack.h), then converts:
//   gather (forward, backward-data): the blocked source with an even CBW, rounded element-wise, is a
//     grid of bf16 pairs along channels (CBW / 2 items per position); weights (OB, SB, K^3, CBW / 2,
//     VB) pairs (w[o][c], w[o][c + 1]). One vdpbf16ps = 2 input channels x 16 outputs.
//   backward-weights (reduces over positions): gy pairs two output positions along x, (gy[2m],
//     gy[2m + 1]) (gy.X = ceil(OW / 2)); x holds (x[p], x[p + stride]) at every position p, so the
//     pair of gy item m meets x at 2m * stride + kw for any tap. Missing partners are zero.
// The drivers are those of the fp32 path (conv3d_simd.h) on Bf16Pair items (conv3d_bf16_simd.h).
#include <omp.h>

#include <algorithm>

#include "bf16.h"
#include "conv3d.h"
#include "conv3d_pack.h"
#include "tensor/cpu.h"

namespace genudc {

using namespace conv3d_detail;

namespace {

constexpr int kVB = 16;  // AVX-512: 16 fp32 accumulators per vector, 16 bf16 pairs per load

bool bf16_accepts(const Conv3dShape& s) { return has_avx512_bf16() && simd_accepts(s) && !is_pointwise(s); }

Bf16Pair* pairs_of(Workspace& ws) { return reinterpret_cast<Bf16Pair*>(ws.data); }

// The fp32 grid g (CBW even, slack included), rounded element-wise: (.., X, CBW / 2) pairs.
BlockedGridT<Bf16Pair> round_channel_pairs(const BlockedGrid& g, Workspace& ws) {
  const int64_t n = g.batch() * g.N + kSlackItems;  // even: CBW and kSlackItems are
  ws = Workspace(n / 2);
  bf16_from_float(g.data, n, reinterpret_cast<uint16_t*>(ws.data));
  return {pairs_of(ws), g.N, g.NB, g.CBW / 2, g.Z, g.Y, g.X};
}

// out[row][m][c] = (g[row][m * step][c], g[row][m * step + partner][c]), a missing partner zero;
// m < out_X, rows of every (n, block, z, y).
BlockedGridT<Bf16Pair> pair_along_x(const BlockedGrid& g, int step, int partner, int out_X, Workspace& ws) {
  BlockedGridT<Bf16Pair> o{nullptr, g.N, g.NB, g.CBW, g.Z, g.Y, out_X};
  ws = Workspace(o.batch() * o.N);
  o.data = pairs_of(ws);
  const int64_t rows = int64_t(g.N) * g.NB * g.Z * g.Y, C = g.CBW;
#pragma omp parallel for schedule(static)
  for (int64_t r = 0; r < rows; ++r) {
    const float* src = g.data + r * g.X * C;
    Bf16Pair* dst = o.data + r * out_X * C;
    if (step == 1) {  // one run over the positions whose partner is in the row, then the rest
      const int full = std::max(0, std::min(out_X, g.X - partner));
      bf16_pairs(src, src + partner * C, full * C, dst);
      bf16_pairs(src + full * C, nullptr, (out_X - full) * C, dst + full * C);
      continue;
    }
    for (int m = 0; m < out_X; ++m) {
      const int p = m * step, q = p + partner;
      bf16_pairs(src + p * C, q < g.X ? src + q * C : nullptr, C, dst + m * C);
    }
  }
  return o;
}

void run_gather_bf16(const Conv3dShape& s, const float* src, bool transposed, const float* w, const float* bias,
                     float* dst) {
  const int n_in = transposed ? s.Cout : s.Cin;
  const int CBW = std::min(n_in + (n_in & 1), kVB);  // channels per block, even (whole pairs)
  Workspace f32_ws(0), src_ws(0);
  const BlockedGrid g = pack_gather_src(s, src, transposed, CBW, f32_ws);
  GatherPlanT<Bf16Pair> p;
  p.src = round_channel_pairs(g, src_ws);
  plan_gather(s, transposed, kVB, bias, dst, p);
  // fp32 (blocks, CBW, VB) -> pairs (blocks, CBW / 2, VB): item (c2, o) = (w[o][2 c2], w[o][2 c2 + 1])
  const int64_t blocks = int64_t(p.OB) * g.NB * s.K * s.K * s.K, half = CBW / 2;
  Workspace wf_ws(blocks * CBW * kVB), w_ws(blocks * half * kVB);
  pack_weights(s, w, transposed, kVB, CBW, p.OB, g.NB, wf_ws.data);
  Bf16Pair* wp = pairs_of(w_ws);
#pragma omp parallel for schedule(static)
  for (int64_t b = 0; b < blocks; ++b)
    for (int c2 = 0; c2 < half; ++c2)
      for (int o = 0; o < kVB; ++o) {
        const float* wf = wf_ws.data + (b * CBW + 2 * c2) * kVB + o;
        wp[(b * half + c2) * kVB + o] = bf16_pair(wf[0], wf[kVB]);
      }
  p.w = wp;
  Workspace row_ws(p.rowbuf_floats * omp_get_max_threads());
  p.rowbuf = row_ws.data;
  conv3d_gather_avx512bf16(p);
}

}  // namespace

bool conv3d_fwd_bf16(const Conv3dShape& s, const float* x, const float* w, const float* b, float* y) {
  if (!bf16_accepts(s)) return false;
  run_gather_bf16(s, x, false, w, b, y);
  return true;
}

bool conv3d_bwd_data_bf16(const Conv3dShape& s, const float* gy, const float* w, float* gx) {
  if (!bf16_accepts(s)) return false;
  run_gather_bf16(s, gy, true, w, nullptr, gx);
  return true;
}

bool conv3d_bwd_weights_bf16(const Conv3dShape& s, const float* x, const float* gy, float* gw, float* gb) {
  if (!bf16_accepts(s)) return false;
  Workspace xf_ws(0), gyf_ws(0), x_ws(0), gy_ws(0);
  const BlockedGrid xf = pack_grid(x, s.N, s.Cin, s.D, s.H, s.W, std::min(s.Cin, kVB), s.pad, xf_ws);
  const BlockedGrid gyf = pack_grid(gy, s.N, s.Cout, s.OD(), s.OH(), s.OW(), kVB, 0, gyf_ws);
  WgradPlanT<Bf16Pair> p;
  p.x = pair_along_x(xf, 1, s.stride, xf.X, x_ws);
  p.gy = pair_along_x(gyf, 2, 1, (gyf.X + 1) / 2, gy_ws);
  wgrad_with_parts(s, kVB, p, conv3d_wgrad_avx512bf16, gw);
  if (gb) add_bias_grad(s, gy, gb);  // fp32: a sum, no products
  return true;
}

}  // namespace genudc
