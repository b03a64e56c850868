// Internal to the GEMM kernels: the packed problem the SIMD drivers (gemm_simd.h) run.
#pragma once
#include <cstdint>

namespace genudc::gemm_detail {

struct GemmPlan {
  int64_t M = 0, N = 0, K = 0;
  const float* A = nullptr;  // op(A) (M, K): A[i * lda + k], or A[k * lda + i] when trans_a
  int64_t lda = 0;
  bool trans_a = false;
  // op(B) (K, N). Full NR-wide panels are read straight from B (row stride ldb) when `direct`
  // (op(B) = B, not transposed); the others come packed from Bp: (panels, K, NR), zero columns past N.
  const float* B = nullptr;
  int64_t ldb = 0;
  bool direct = false;
  const float* Bp = nullptr;
  float alpha = 1.f, beta = 0.f;
  float* C = nullptr;  // (M, N), row stride ldc
  int64_t ldc = 0;
};

inline int gemm_panel_width(bool avx512) { return avx512 ? 32 : 16; }  // NR
void gemm_avx512(const GemmPlan& p);
void gemm_avx2(const GemmPlan& p);

}  // namespace genudc::gemm_detail
