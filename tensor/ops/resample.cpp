// Nearest upsampling x2 and average pooling x2 over the D, H, W dims of (N, C, D, H, W).
#include <stdexcept>

#include "../ops.h"
#include "../profiler.h"
#include "internal.h"
#include "op_steps.h"
#include "resample_ref.h"

namespace genudc {

static void check_5d(const char* op, const Tensor& x) {
  if (x.dim() != 5) throw std::invalid_argument(std::string(op) + ": expects (N, C, D, H, W), got " + x.shape().str());
}

// x and its 8x larger counterpart, read once and written once
static void add_resample_traffic(const Tensor& x) { profiler::add_float_traffic(9.0 * double(x.numel())); }

Tensor upsample2x_forward(const Tensor& x) {
  const Shape& s = x.shape();
  Tensor y = Tensor::empty({s[0], s[1], 2 * s[2], 2 * s[3], 2 * s[4]});
  upsample2x_fwd_ref(s[0] * s[1], s[2], s[3], s[4], x.data(), y.data());
  add_resample_traffic(x);
  return y;
}

// gx (P, D, H, W) = the sums of gy over each 2x2x2 block, added in upsample2x_bwd_ref's order (the
// same bits as it gives adding into zeros), one output row at a time from 4 contiguous gy rows and
// without the zeroing pass: 1.5-1.7 ms vs 1.8-2.1 ms for zeroing + the reference (32 channels, 16^3
// out, N = 4, 1 thread CPU time; it reads 16 MiB, near the memory bandwidth).
static void upsample2x_bwd_rows(int64_t P, int64_t D, int64_t H, int64_t W, const float* gy, float* gx) {
  const int64_t OH = 2 * H, OW = 2 * W, rows = P * D * H;
  const profiler::Region region("upsample2x.bwd");
#pragma omp parallel for schedule(static) if (rows * W > kParallelGrain) firstprivate(region)
  for (int64_t r = 0; r < rows; ++r) {  // r = (p * D + z) * H + y
    const int64_t pz = r / H, y = r % H;
    const float* g00 = gy + (2 * pz * OH + 2 * y) * OW;  // (dz, dy) = (0, 0); gy plane 2 z of item p
    const float *g01 = g00 + OW, *g10 = g00 + OH * OW, *g11 = g10 + OW;
    float* d = gx + r * W;
#pragma omp simd
    for (int64_t x = 0; x < W; ++x) {
      float s = 0.f;
      s += g00[2 * x], s += g00[2 * x + 1], s += g01[2 * x], s += g01[2 * x + 1];
      s += g10[2 * x], s += g10[2 * x + 1], s += g11[2 * x], s += g11[2 * x + 1];
      d[x] = 0.f + s;  // as the reference's += into 0 (-0 sums give +0)
    }
  }
}

Tensor upsample2x_backward(const Tensor& gy, const Shape& x) {
  const Tensor gc = gy.contiguous();
  Tensor gx = Tensor::empty(x);
  upsample2x_bwd_rows(x[0] * x[1], x[2], x[3], x[4], gc.data(), gx.data());
  add_resample_traffic(gx);
  return gx;
}

Tensor upsample_nearest2x(const Tensor& x) {
  const profiler::OpScope prof("upsample_nearest2x");
  check_5d("upsample_nearest2x", x);
  Tensor y = upsample2x_forward(x.contiguous());
  if (needs_grad({&x}))
    record(y, "upsample_nearest2x", {x},
           [x = GradRef(x)](const Tensor& g) { accumulate_grad(x, upsample2x_backward(g, x.shape())); });
  return y;
}

Tensor avg_pool2x(const Tensor& x) {
  const profiler::OpScope prof("avg_pool2x");
  check_5d("avg_pool2x", x);
  const Tensor xc = x.contiguous();
  const Shape& s = xc.shape();
  const int64_t P = s[0] * s[1], D = s[2], H = s[3], W = s[4];
  if (D % 2 || H % 2 || W % 2) throw std::invalid_argument("avg_pool2x: odd spatial extent in " + s.str());
  Tensor y = Tensor::empty({s[0], s[1], D / 2, H / 2, W / 2});
  avgpool2x_fwd_ref(P, D, H, W, xc.data(), y.data());
  add_resample_traffic(y);
  if (needs_grad({&x}))
    record(y, "avg_pool2x", {x}, [x = GradRef(x), P, D, H, W](const Tensor& g) {
      const Tensor gc = g.contiguous();
      Tensor gx = Tensor::zeros(x.shape());
      avgpool2x_bwd_ref(P, D, H, W, gc.data(), gx.data());
      add_resample_traffic(gc);
      accumulate_grad(x, gx);
    });
  return y;
}

}  // namespace genudc
