// Single-precision GEMM on row-major buffers: C = alpha * op(A) @ op(B) + beta * C, where op(A) is
// (M, K) and op(B) is (K, N); trans_a / trans_b mean A is stored (K, M) / B is stored (N, K).
// lda/ldb/ldc are row strides in elements. beta = 0 overwrites C (NaN in C does not propagate).
#pragma once
#include <cstdint>

#include "tensor/cpu.h"
#include "tensor/precision.h"

namespace genudc {

void gemm(bool trans_a, bool trans_b, int64_t M, int64_t N, int64_t K, float alpha, const float* A, int64_t lda,
          const float* B, int64_t ldb, float beta, float* C, int64_t ldc, Precision prec = Precision::fp32);

// The SIMD GEMM for one ISA (what gemm() runs for best_isa()); tests cover both ISAs with it.
// Accepts every shape (returns true).
bool gemm_simd(Isa isa, bool trans_a, bool trans_b, int64_t M, int64_t N, int64_t K, float alpha, const float* A,
               int64_t lda, const float* B, int64_t ldb, float beta, float* C, int64_t ldc);

// The bf16 GEMM (vdpbf16ps, gemm_bf16.cpp), same contract: op(A) and op(B) rounded to bf16, fp32
// accumulation and C; alpha and beta stay fp32. False, touching nothing, without AVX512-BF16
// (has_avx512_bf16, bf16.h). gemm(..., Precision::bf16) runs it where it can, the fp32 GEMM elsewhere.
bool gemm_bf16(bool trans_a, bool trans_b, int64_t M, int64_t N, int64_t K, float alpha, const float* A, int64_t lda,
               const float* B, int64_t ldb, float beta, float* C, int64_t ldc);

template <class T>
void gemm_ref(bool trans_a, bool trans_b, int64_t M, int64_t N, int64_t K, T alpha, const T* A, int64_t lda,
              const T* B, int64_t ldb, T beta, T* C, int64_t ldc);

}  // namespace genudc
