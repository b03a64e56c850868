// Scalar reference attention. It builds one row of scores (T) per query, in double; the fast kernels
// tile and never hold a T x T matrix.
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <vector>

#include "attention.h"

namespace genudc {

// q, k, v: (B, Dh, T)  ->  o: (B, Dh, T) =, lse: (B, T) =
template <class T_>
void attention_fwd_ref(const AttentionShape& s, const T_* q, const T_* k, const T_* v, T_* o, T_* lse) {
  const int B = s.B, Dh = s.Dh, T = s.T;
  const double scale = s.scale;
#pragma omp parallel for collapse(2) schedule(static)
  for (int b = 0; b < B; ++b)
    for (int i = 0; i < T; ++i) {
      const int64_t base = int64_t(b) * Dh * T;
      std::vector<double> p(T);  // p[j] = exp(scale * q_i . k_j - max)
      double mx = -INFINITY;
      for (int j = 0; j < T; ++j) {
        double dot = 0.0;
        for (int d = 0; d < Dh; ++d) dot += double(q[base + int64_t(d) * T + i]) * double(k[base + int64_t(d) * T + j]);
        p[j] = scale * dot;
        mx = std::max(mx, p[j]);
      }
      double sum = 0.0;
      for (int j = 0; j < T; ++j) sum += (p[j] = std::exp(p[j] - mx));
      for (int d = 0; d < Dh; ++d) {
        double acc = 0.0;
        for (int j = 0; j < T; ++j) acc += p[j] * double(v[base + int64_t(d) * T + j]);
        o[base + int64_t(d) * T + i] = T_(acc / sum);
      }
      lse[int64_t(b) * T + i] = T_(mx + std::log(sum));
    }
}

// With P = softmax(S), S = scale * Q^T K (rows i = queries):  dV = dO P^T,  dP = dO^T V,
// dS_ij = P_ij (dP_ij - sum_d dO_di O_di),  dQ = scale * K dS^T,  dK = scale * Q dS.
// q, k, v, o, go: (B, Dh, T), lse: (B, T)  ->  gq, gk, gv: (B, Dh, T) +=
template <class T_>
void attention_bwd_ref(const AttentionShape& s, const T_* q, const T_* k, const T_* v, const T_* o, const T_* lse,
                       const T_* go, T_* gq, T_* gk, T_* gv) {
  const int B = s.B, Dh = s.Dh, T = s.T;
  const double scale = s.scale;
#pragma omp parallel for schedule(static)
  for (int b = 0; b < B; ++b) {
    const int64_t base = int64_t(b) * Dh * T;
    auto at = [base, T](const T_* t, int d, int j) { return double(t[base + int64_t(d) * T + j]); };
    std::vector<double> P(int64_t(T) * T), dS(int64_t(T) * T);  // (T queries, T keys)
    for (int i = 0; i < T; ++i) {
      double delta = 0.0;  // sum_d dO_di O_di
      for (int d = 0; d < Dh; ++d) delta += at(go, d, i) * at(o, d, i);
      for (int j = 0; j < T; ++j) {
        double dot = 0.0, dp = 0.0;
        for (int d = 0; d < Dh; ++d) {
          dot += at(q, d, i) * at(k, d, j);
          dp += at(go, d, i) * at(v, d, j);
        }
        const double p = std::exp(scale * dot - double(lse[int64_t(b) * T + i]));
        P[int64_t(i) * T + j] = p;
        dS[int64_t(i) * T + j] = p * (dp - delta);
      }
    }
    for (int d = 0; d < Dh; ++d)
      for (int j = 0; j < T; ++j) {
        double acc_v = 0.0, acc_k = 0.0, acc_q = 0.0;
        for (int i = 0; i < T; ++i) {
          acc_v += P[int64_t(i) * T + j] * at(go, d, i);
          acc_k += dS[int64_t(i) * T + j] * at(q, d, i);
          acc_q += dS[int64_t(j) * T + i] * at(k, d, i);  // here j is the query, i the key
        }
        const int64_t e = base + int64_t(d) * T + j;
        gv[e] = T_(double(gv[e]) + acc_v);
        gk[e] = T_(double(gk[e]) + scale * acc_k);
        gq[e] = T_(double(gq[e]) + scale * acc_q);
      }
  }
}

template void attention_fwd_ref<float>(const AttentionShape&, const float*, const float*, const float*, float*,
                                       float*);
template void attention_fwd_ref<double>(const AttentionShape&, const double*, const double*, const double*,
                                        double*, double*);
template void attention_bwd_ref<float>(const AttentionShape&, const float*, const float*, const float*,
                                       const float*, const float*, const float*, float*, float*, float*);
template void attention_bwd_ref<double>(const AttentionShape&, const double*, const double*, const double*,
                                        const double*, const double*, const double*, double*, double*, double*);

}  // namespace genudc
