// Scalar reference GEMM: C = alpha * op(A) @ op(B) + beta * C, one output element per loop body.
#include "gemm.h"

namespace genudc {

// op(A): (M, K), stored (M, K) with row stride lda, or (K, M) when trans_a.
// op(B): (K, N), stored (K, N) with row stride ldb, or (N, K) when trans_b.   C: (M, N), row stride ldc.
template <class T>
void gemm_ref(bool trans_a, bool trans_b, int64_t M, int64_t N, int64_t K, T alpha, const T* A, int64_t lda,
              const T* B, int64_t ldb, T beta, T* C, int64_t ldc) {
#pragma omp parallel for schedule(static)
  for (int64_t i = 0; i < M; ++i)
    for (int64_t j = 0; j < N; ++j) {
      double acc = 0.0;
      for (int64_t k = 0; k < K; ++k) {
        const T a = trans_a ? A[k * lda + i] : A[i * lda + k];
        const T b = trans_b ? B[j * ldb + k] : B[k * ldb + j];
        acc += double(a) * double(b);
      }
      T& c = C[i * ldc + j];
      c = beta == T(0) ? T(double(alpha) * acc) : T(double(alpha) * acc + double(beta) * double(c));
    }
}

template void gemm_ref<float>(bool, bool, int64_t, int64_t, int64_t, float, const float*, int64_t, const float*,
                              int64_t, float, float*, int64_t);
template void gemm_ref<double>(bool, bool, int64_t, int64_t, int64_t, double, const double*, int64_t,
                               const double*, int64_t, double, double*, int64_t);

}  // namespace genudc
