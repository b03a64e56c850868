// GroupNorm kernels: x, y: (N, C, S) with S = prod of spatial extents, C % G == 0.
// y = (x - mean_g) * rstd_g * gamma_c + beta_c; mean, rstd: (N, G) saved for backward.
// gamma / beta may be null (1 and 0). With `silu` set, y = silu(norm(x)) (the fused ResBlock pattern).
// fwd OVERWRITES y, mean, rstd; apply OVERWRITES y from fwd's mean and rstd (fwd's y, bit for bit,
// without the statistics passes: the fused norm-conv ops' recomputed forward); bwd ACCUMULATES into
// gx, ggamma, gbeta (each may be null: not wanted), or with overwrite_gx sets gx: the bits of zeroing
// gx and accumulating, without the zeroing pass (the SIMD kernels add their value to 0 instead of to
// the loaded gx; the reference zeroes gx first); gx may be gy itself (with overwrite_gx; gy is lost).
// bwd with y not null also OVERWRITES y with fwd's y (apply's bits) from the pass over x it makes
// anyway: the fused norm-conv ops' backward.
#pragma once
#include <cstdint>

#include "tensor/cpu.h"

namespace genudc {

struct GroupNormShape {
  int N, C, G;
  int64_t S;
  float eps;
  bool silu;  // fused SiLU after the affine
};

void group_norm_fwd(const GroupNormShape& s, const float* x, const float* gamma, const float* beta, float* y,
                    float* mean, float* rstd);
void group_norm_apply(const GroupNormShape& s, const float* x, const float* gamma, const float* beta,
                      const float* mean, const float* rstd, float* y);
void group_norm_bwd(const GroupNormShape& s, const float* x, const float* gamma, const float* beta,
                    const float* mean, const float* rstd, const float* gy, float* gx, float* ggamma, float* gbeta,
                    bool overwrite_gx = false, float* y = nullptr);

// The SIMD kernels for one ISA (what the entry points run for best_isa()); false = shape refused.
bool group_norm_fwd_simd(Isa isa, const GroupNormShape& s, const float* x, const float* gamma, const float* beta,
                         float* y, float* mean, float* rstd);
bool group_norm_apply_simd(Isa isa, const GroupNormShape& s, const float* x, const float* gamma, const float* beta,
                           const float* mean, const float* rstd, float* y);
bool group_norm_bwd_simd(Isa isa, const GroupNormShape& s, const float* x, const float* gamma, const float* beta,
                         const float* mean, const float* rstd, const float* gy, float* gx, float* ggamma,
                         float* gbeta, bool overwrite_gx = false, float* y = nullptr);

template <class T>
void group_norm_fwd_ref(const GroupNormShape& s, const T* x, const T* gamma, const T* beta, T* y, T* mean, T* rstd);
template <class T>
void group_norm_bwd_ref(const GroupNormShape& s, const T* x, const T* gamma, const T* beta, const T* mean,
                        const T* rstd, const T* gy, T* gx, T* ggamma, T* gbeta);

}  // namespace genudc
