// No FP contraction in this file: the products are fused exactly where the code says fma (see
// adamw_kernel.h), so the vector and scalar paths give the same bits, whatever the compiler.
#pragma GCC optimize("fp-contract=off")
#include "nn/adamw_kernel.h"

#include <immintrin.h>

#include <cmath>

namespace genudc::nn {

namespace {

inline float adamw_element(const AdamWScalars& k, float& p, float& m, float& v, float g_raw) {
  const float g = g_raw * k.grad_scale;
  const float decayed = p * k.decay;
  m = std::fma(m, k.beta1, k.one_minus_b1 * g);
  v = std::fma(v, k.beta2, k.one_minus_b2 * g * g);
  p = decayed + k.neg_step * m / (std::sqrt(v) / k.bias2_sqrt + k.eps);
  return p;
}

inline void ema_element(float d, float one_minus_d, float p, float& s) { s = std::fma(d, s, one_minus_d * p); }

}  // namespace

void adamw_update_ref(const AdamWScalars& k, float* P, float* M, float* V, const float* G, float* S, int64_t n) {
  const float one_minus_d = 1.0f - k.ema_decay;
  for (int64_t j = 0; j < n; ++j) {
    const float p = adamw_element(k, P[j], M[j], V[j], G[j]);
    if (S) ema_element(k.ema_decay, one_minus_d, p, S[j]);
  }
}

void adamw_update(const AdamWScalars& k, float* P, float* M, float* V, const float* G, float* S, int64_t n) {
  const __m256 scale = _mm256_set1_ps(k.grad_scale), decay = _mm256_set1_ps(k.decay);
  const __m256 b1 = _mm256_set1_ps(k.beta1), omb1 = _mm256_set1_ps(k.one_minus_b1);
  const __m256 b2 = _mm256_set1_ps(k.beta2), omb2 = _mm256_set1_ps(k.one_minus_b2);
  const __m256 b2s = _mm256_set1_ps(k.bias2_sqrt), neg = _mm256_set1_ps(k.neg_step), eps = _mm256_set1_ps(k.eps);
  const float one_minus_d = 1.0f - k.ema_decay;
  const __m256 d = _mm256_set1_ps(k.ema_decay), omd = _mm256_set1_ps(one_minus_d);
  int64_t j = 0;
  for (; j + 8 <= n; j += 8) {
    const __m256 g = _mm256_mul_ps(_mm256_loadu_ps(G + j), scale);
    const __m256 decayed = _mm256_mul_ps(_mm256_loadu_ps(P + j), decay);
    const __m256 m = _mm256_fmadd_ps(_mm256_loadu_ps(M + j), b1, _mm256_mul_ps(omb1, g));
    const __m256 v = _mm256_fmadd_ps(_mm256_loadu_ps(V + j), b2, _mm256_mul_ps(_mm256_mul_ps(omb2, g), g));
    const __m256 denom = _mm256_add_ps(_mm256_div_ps(_mm256_sqrt_ps(v), b2s), eps);
    const __m256 p = _mm256_add_ps(decayed, _mm256_div_ps(_mm256_mul_ps(neg, m), denom));
    _mm256_storeu_ps(M + j, m);
    _mm256_storeu_ps(V + j, v);
    _mm256_storeu_ps(P + j, p);
    if (S) _mm256_storeu_ps(S + j, _mm256_fmadd_ps(d, _mm256_loadu_ps(S + j), _mm256_mul_ps(omd, p)));
  }
  adamw_update_ref(k, P + j, M + j, V + j, G + j, S ? S + j : nullptr, n - j);
}

void ema_blend_ref(float d, const float* P, float* S, int64_t n) {
  const float one_minus_d = 1.0f - d;
  for (int64_t j = 0; j < n; ++j) ema_element(d, one_minus_d, P[j], S[j]);
}

void ema_blend(float d, const float* P, float* S, int64_t n) {
  const __m256 dv = _mm256_set1_ps(d), omd = _mm256_set1_ps(1.0f - d);
  int64_t j = 0;
  for (; j + 8 <= n; j += 8)
    _mm256_storeu_ps(S + j, _mm256_fmadd_ps(dv, _mm256_loadu_ps(S + j), _mm256_mul_ps(omd, _mm256_loadu_ps(P + j))));
  ema_blend_ref(d, P + j, S + j, n - j);
}

double sum_squares_ref(const float* G, int64_t n) {
  double lane[kSquareLanes] = {};
  for (int64_t j = 0; j < n; ++j) lane[j % kSquareLanes] = std::fma(double(G[j]), double(G[j]), lane[j % kSquareLanes]);
  double s = 0;
  for (double l : lane) s += l;
  return s;
}

double sum_squares(const float* G, int64_t n) {
  static_assert(kSquareLanes == 32, "8 vectors of 4 doubles");
  __m256d acc[8];  // acc[v][i]: lane 4 v + i
  for (__m256d& a : acc) a = _mm256_setzero_pd();
  int64_t j = 0;
  for (; j + kSquareLanes <= n; j += kSquareLanes)
    for (int v = 0; v < 8; ++v) {
      const __m256d g = _mm256_cvtps_pd(_mm_loadu_ps(G + j + 4 * v));
      acc[v] = _mm256_fmadd_pd(g, g, acc[v]);
    }
  alignas(32) double lane[kSquareLanes];
  for (int v = 0; v < 8; ++v) _mm256_store_pd(lane + 4 * v, acc[v]);
  for (int l = 0; j < n; ++j, ++l) lane[l] = std::fma(double(G[j]), double(G[j]), lane[l]);
  double s = 0;
  for (double l : lane) s += l;
  return s;
}

}  // namespace genudc::nn
