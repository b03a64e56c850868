// Scalar reference GroupNorm (+ fused SiLU), sums in double. One (n, group) per loop body.
#include <cmath>
#include <cstdint>

#include "group_norm.h"

namespace genudc {

namespace {
inline double sigmoid(double z) { return 1.0 / (1.0 + std::exp(-z)); }
}  // namespace

// x: (N, C, S), gamma, beta: (C) or null  ->  y: (N, C, S) =, mean, rstd: (N, G) =
template <class T>
void group_norm_fwd_ref(const GroupNormShape& s, const T* x, const T* gamma, const T* beta, T* y, T* mean, T* rstd) {
  const int N = s.N, C = s.C, G = s.G, CG = C / G;
  const int64_t S = s.S, GS = int64_t(CG) * S;  // elements per group
#pragma omp parallel for collapse(2) schedule(static)
  for (int n = 0; n < N; ++n)
    for (int g = 0; g < G; ++g) {
      const int64_t base = (int64_t(n) * C + int64_t(g) * CG) * S;  // the group is contiguous
      double sum = 0.0;
      for (int64_t e = 0; e < GS; ++e) sum += double(x[base + e]);
      const double mu = sum / double(GS);
      double sq = 0.0;
      for (int64_t e = 0; e < GS; ++e) sq += (double(x[base + e]) - mu) * (double(x[base + e]) - mu);
      const double rs = 1.0 / std::sqrt(sq / double(GS) + double(s.eps));  // biased variance, as PyTorch
      for (int cg = 0; cg < CG; ++cg) {
        const int c = g * CG + cg;
        const double ga = gamma ? double(gamma[c]) : 1.0, be = beta ? double(beta[c]) : 0.0;
        for (int64_t i = 0; i < S; ++i) {
          const int64_t e = base + int64_t(cg) * S + i;
          const double z = (double(x[e]) - mu) * rs * ga + be;
          y[e] = T(s.silu ? z * sigmoid(z) : z);
        }
      }
      mean[int64_t(n) * G + g] = T(mu);
      rstd[int64_t(n) * G + g] = T(rs);
    }
}

// z = xhat * gamma + beta, y = silu(z) or z.  gz = gy * dy/dz,  gbeta += sum gz,  ggamma += sum gz * xhat,
// gx += rstd * (gxhat - mean_g(gxhat) - xhat * mean_g(gxhat * xhat)) with gxhat = gz * gamma.
// x, gy: (N, C, S), mean, rstd: (N, G)  ->  gx: (N, C, S) +=, ggamma, gbeta: (C) +=  (each may be null)
template <class T>
void group_norm_bwd_ref(const GroupNormShape& s, const T* x, const T* gamma, const T* beta, const T* mean,
                        const T* rstd, const T* gy, T* gx, T* ggamma, T* gbeta) {
  const int N = s.N, C = s.C, G = s.G, CG = C / G;
  const int64_t S = s.S, GS = int64_t(CG) * S;
  auto xhat_at = [&](int n, int g, int64_t e) {
    return (double(x[e]) - double(mean[int64_t(n) * G + g])) * double(rstd[int64_t(n) * G + g]);
  };
  auto gz_at = [&](int n, int g, int c, int64_t e) {  // dL/dz at element e of channel c
    if (!s.silu) return double(gy[e]);
    const double z = xhat_at(n, g, e) * (gamma ? double(gamma[c]) : 1.0) + (beta ? double(beta[c]) : 0.0);
    const double sg = sigmoid(z);
    return double(gy[e]) * sg * (1.0 + z * (1.0 - sg));
  };
  if (ggamma || gbeta) {
#pragma omp parallel for schedule(static)
    for (int c = 0; c < C; ++c) {
      const int g = c / CG;
      double sum_gz = 0.0, sum_gz_xhat = 0.0;
      for (int n = 0; n < N; ++n)
        for (int64_t i = 0; i < S; ++i) {
          const int64_t e = (int64_t(n) * C + c) * S + i;
          const double gz = gz_at(n, g, c, e);
          sum_gz += gz;
          sum_gz_xhat += gz * xhat_at(n, g, e);
        }
      if (gbeta) gbeta[c] = T(double(gbeta[c]) + sum_gz);
      if (ggamma) ggamma[c] = T(double(ggamma[c]) + sum_gz_xhat);
    }
  }
  if (!gx) return;
#pragma omp parallel for collapse(2) schedule(static)
  for (int n = 0; n < N; ++n)
    for (int g = 0; g < G; ++g) {
      const int64_t base = (int64_t(n) * C + int64_t(g) * CG) * S;
      double sum_gxhat = 0.0, sum_gxhat_xhat = 0.0;
      for (int64_t e = base; e < base + GS; ++e) {
        const int c = int((e / S) % C);
        const double gxhat = gz_at(n, g, c, e) * (gamma ? double(gamma[c]) : 1.0);
        sum_gxhat += gxhat;
        sum_gxhat_xhat += gxhat * xhat_at(n, g, e);
      }
      const double m1 = sum_gxhat / double(GS), m2 = sum_gxhat_xhat / double(GS);
      const double rs = double(rstd[int64_t(n) * G + g]);
      for (int64_t e = base; e < base + GS; ++e) {
        const int c = int((e / S) % C);
        const double gxhat = gz_at(n, g, c, e) * (gamma ? double(gamma[c]) : 1.0);
        gx[e] = T(double(gx[e]) + rs * (gxhat - m1 - xhat_at(n, g, e) * m2));
      }
    }
}

template void group_norm_fwd_ref<float>(const GroupNormShape&, const float*, const float*, const float*, float*,
                                        float*, float*);
template void group_norm_fwd_ref<double>(const GroupNormShape&, const double*, const double*, const double*,
                                         double*, double*, double*);
template void group_norm_bwd_ref<float>(const GroupNormShape&, const float*, const float*, const float*,
                                        const float*, const float*, const float*, float*, float*, float*);
template void group_norm_bwd_ref<double>(const GroupNormShape&, const double*, const double*, const double*,
                                         const double*, const double*, const double*, double*, double*, double*);

}  // namespace genudc
