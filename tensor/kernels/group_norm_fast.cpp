// GroupNorm dispatcher: the SIMD drivers for the best ISA, then the fixed-order reduction of the
// per-(n, c) sums into ggamma / gbeta.

#include <algorithm>
#include <vector>

#include "group_norm.h"
#include "group_norm_drivers.h"
#include "tensor/cpu.h"
#include "tensor/tensor.h"

namespace genudc {

namespace {
bool simd_accepts(const GroupNormShape& s) { return s.N > 0 && s.G > 0 && s.C % s.G == 0 && s.S > 0; }

// FLOP-equivalents per element for SerialIfSmall (tensor/cpu.h: kSerialWork ~ 20 us on one core). Not
// the 8 of a plain memory-bound pass: the kernels read x two or three times, and the SiLU costs an
// exp per element. Measured (AVX-512, 1 thread, N 8 x C 32 x 8^3 = 131,072 elements, loaded machine,
// best of 7): forward 32 us (55 with SiLU), backward 49 us (68): 20 us is 38-80 K elements, i.e.
// 50-105 per element. At the 8^3 latents (131 K elements) both now split over the threads (they ran on
// one, the other thread idle); the 4^3 ones (32 K) stay on one. The same bits either way: one task per
// (n, group), the channel sums added in a fixed order.
double work_per_element(const GroupNormShape& s, bool backward) {
  if (backward) return s.silu ? 80.0 : 64.0;
  return s.silu ? 64.0 : 48.0;
}
}  // namespace

bool group_norm_fwd_simd(Isa isa, const GroupNormShape& s, const float* x, const float* gamma, const float* beta,
                         float* y, float* mean, float* rstd) {
  if (!simd_accepts(s)) return false;
  if (isa == Isa::avx512)
    group_norm_detail::group_norm_fwd_avx512(s, x, gamma, beta, y, mean, rstd);
  else
    group_norm_detail::group_norm_fwd_avx2(s, x, gamma, beta, y, mean, rstd);
  return true;
}

bool group_norm_apply_simd(Isa isa, const GroupNormShape& s, const float* x, const float* gamma, const float* beta,
                           const float* mean, const float* rstd, float* y) {
  if (!simd_accepts(s)) return false;
  if (isa == Isa::avx512)
    group_norm_detail::group_norm_apply_avx512(s, x, gamma, beta, mean, rstd, y);
  else
    group_norm_detail::group_norm_apply_avx2(s, x, gamma, beta, mean, rstd, y);
  return true;
}

bool group_norm_bwd_simd(Isa isa, const GroupNormShape& s, const float* x, const float* gamma, const float* beta,
                         const float* mean, const float* rstd, const float* gy, float* gx, float* ggamma,
                         float* gbeta, bool overwrite_gx, float* y) {
  if (!simd_accepts(s)) return false;
  Tensor part_t = Tensor::empty(Shape{int64_t(s.N) * s.C * 2});
  float* part = part_t.data();  // (N, C, 2): sum gz, sum gz * xhat
  if (isa == Isa::avx512)
    group_norm_detail::group_norm_bwd_avx512(s, x, gamma, beta, mean, rstd, gy, gx, part, overwrite_gx, y);
  else
    group_norm_detail::group_norm_bwd_avx2(s, x, gamma, beta, mean, rstd, gy, gx, part, overwrite_gx, y);
  for (int c = 0; c < s.C; ++c) {
    float sgz = 0.f, sgzx = 0.f;
    for (int n = 0; n < s.N; ++n) {
      sgz += part[(int64_t(n) * s.C + c) * 2];
      sgzx += part[(int64_t(n) * s.C + c) * 2 + 1];
    }
    if (gbeta) gbeta[c] += sgz;
    if (ggamma) ggamma[c] += sgzx;
  }
  return true;
}

void group_norm_fwd(const GroupNormShape& s, const float* x, const float* gamma, const float* beta, float* y,
                    float* mean, float* rstd) {
  const SerialIfSmall serial(work_per_element(s, false) * s.N * s.C * double(s.S));
  if (!group_norm_fwd_simd(best_isa(), s, x, gamma, beta, y, mean, rstd))
    group_norm_fwd_ref<float>(s, x, gamma, beta, y, mean, rstd);
}

void group_norm_apply(const GroupNormShape& s, const float* x, const float* gamma, const float* beta,
                      const float* mean, const float* rstd, float* y) {
  const SerialIfSmall serial(work_per_element(s, false) * s.N * s.C * double(s.S));
  if (group_norm_apply_simd(best_isa(), s, x, gamma, beta, mean, rstd, y)) return;
  std::vector<float> m(size_t(s.N) * s.G), r(m.size());  // refused shapes: the reference's own statistics
  group_norm_fwd_ref<float>(s, x, gamma, beta, y, m.data(), r.data());
}

void group_norm_bwd(const GroupNormShape& s, const float* x, const float* gamma, const float* beta,
                    const float* mean, const float* rstd, const float* gy, float* gx, float* ggamma, float* gbeta,
                    bool overwrite_gx, float* y) {
  const SerialIfSmall serial(work_per_element(s, true) * s.N * s.C * double(s.S));
  if (group_norm_bwd_simd(best_isa(), s, x, gamma, beta, mean, rstd, gy, gx, ggamma, gbeta, overwrite_gx, y)) return;
  if (y) group_norm_apply(s, x, gamma, beta, mean, rstd, y);  // refused shapes: apply's own fallback
  const int64_t n = int64_t(s.N) * s.C * s.S;
  std::vector<float> gy_copy;  // gx over gy: the reference reads gy after gx is zeroed
  if (gx && gx == gy) gy_copy.assign(gy, gy + n), gy = gy_copy.data();
  if (gx && overwrite_gx) std::fill_n(gx, n, 0.f);
  group_norm_bwd_ref<float>(s, x, gamma, beta, mean, rstd, gy, gx, ggamma, gbeta);
}

}  // namespace genudc
