// conv3d in bf16 (operands rounded to bf16, fp32 accumulation, fp32 output) on AVX512-BF16: the
// dispatcher (baseline flags). It repacks like the fp32 one (conv3d_pack.h) and converts:
//   gather (forward, backward-data): the blocked source with an even CBW, rounded while packing, is a
//     grid of bf16 pairs along channels (CBW / 2 items per position); weights (OB, SB, K^3, CBW / 2,
//     VB) pairs (w[o][c], w[o][c + 1]). One vdpbf16ps = 2 input channels x 16 outputs.
//   backward-weights (reduces over positions): gy pairs two output positions along x, (gy[2m],
//     gy[2m + 1]) (gy.X = ceil(OW / 2)); x holds (x[p], x[p + stride]) at every position p, so the
//     pair of gy item m meets x at 2m * stride + kw for any tap. Missing partners are zero. Both are
//     paired while they are packed (pack_grid_pairs_x).
// The drivers are those of the fp32 path (conv3d_simd.h) on Bf16Pair items (conv3d_bf16_simd.h).
#include <omp.h>

#include <algorithm>

#include "bf16.h"
#include "conv3d.h"
#include "conv3d_pack.h"
#include "tensor/cpu.h"
#include "tensor/profiler.h"

namespace genudc {

using namespace conv3d_detail;

namespace {

constexpr int kVB = 16;  // AVX-512: 16 fp32 accumulators per vector, 16 bf16 pairs per load

bool bf16_accepts(const Conv3dShape& s) { return has_avx512_bf16() && simd_accepts(s) && !is_pointwise(s); }

Bf16Pair* pairs_of(Workspace& ws) { return reinterpret_cast<Bf16Pair*>(ws.data); }

// Forward (dst = y), or backward-data (dst = gx, += unless overwrite: every row stored, as run_gather's).
void run_gather_bf16(const Conv3dShape& s, const float* src, bool transposed, const float* w, const float* bias,
                     float* dst, bool overwrite = false) {
  const int n_in = transposed ? s.Cout : s.Cin;
  const int CBW = std::min(n_in + (n_in & 1), kVB);  // channels per block, even (whole pairs)
  Workspace src_ws(0);
  GatherPlanT<Bf16Pair> p;
  p.src = pack_gather_src_bf16(s, src, transposed, CBW, src_ws);  // rounded while packing
  plan_gather(s, transposed, kVB, bias, dst, p);
  if (overwrite) p.accumulate = false;
  const int64_t items = int64_t(p.OB) * p.src.NB * s.K * s.K * s.K * (CBW / 2) * kVB;
  Workspace w_ws(items);
  Bf16Pair* wp = pairs_of(w_ws);
  pack_weights_bf16(s, w, transposed, kVB, CBW, p.OB, p.src.NB, wp);  // rounded while packing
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

bool conv3d_bwd_data_bf16(const Conv3dShape& s, const float* gy, const float* w, float* gx, bool overwrite) {
  if (!bf16_accepts(s)) return false;
  run_gather_bf16(s, gy, true, w, nullptr, gx, overwrite);
  return true;
}

bool conv3d_bwd_weights_bf16(const Conv3dShape& s, const float* x, const float* gy, float* gw, float* gb,
                             bool overwrite) {
  if (!bf16_accepts(s)) return false;
  Workspace x_ws(0), gy_ws(0);
  WgradPlanT<Bf16Pair> p;  // paired along x while packing (conv3d_pack.h)
  const GridMargins xm = gather_margins(s, false);  // the cells the forward's taps read
  p.x = pack_grid_pairs_x(x, s.N, s.Cin, s.D, s.H, s.W, std::min(s.Cin, kVB), xm, 1, s.stride, s.W + xm.lo + xm.hi[2],
                          x_ws);
  p.gy = pack_grid_pairs_x(gy, s.N, s.Cout, s.OD(), s.OH(), s.OW(), kVB, 0, 2, 1, (s.OW() + 1) / 2, gy_ws);
  wgrad_with_parts(s, kVB, p, conv3d_wgrad_avx512bf16, gw, overwrite);
  if (gb) add_bias_grad(s, gy, gb);  // fp32: a sum, no products
  return true;
}

}  // namespace genudc
