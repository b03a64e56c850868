// GEMM dispatcher: packs the op(B) panels the driver cannot read in place (transposed B, the
// partial last panel) into a caching-allocator buffer and runs the SIMD driver of the best ISA.
#include <algorithm>

#include "gemm.h"
#include "gemm_plan.h"
#include "tensor/cpu.h"
#include "tensor/profiler.h"
#include "tensor/tensor.h"

namespace genudc {

bool gemm_simd(Isa isa, bool trans_a, bool trans_b, int64_t M, int64_t N, int64_t K, float alpha, const float* A,
               int64_t lda, const float* B, int64_t ldb, float beta, float* C, int64_t ldc) {
  if (M <= 0 || N <= 0) return true;
  const bool avx512 = isa == Isa::avx512;
  const int NR = gemm_detail::gemm_panel_width(avx512);
  const int64_t panels = (N + NR - 1) / NR;
  // Packed panels: all of them when B is transposed, else only the partial last one.
  const bool direct = !trans_b;
  const int64_t first_packed = direct ? N / NR : 0;
  Tensor bp = Tensor::empty(Shape{std::max<int64_t>(1, panels * K * NR)});
  float* Bp = bp.data();
  // Bp[jp][k][jj] = op(B)[k][jp * NR + jj], op(B)[k][j] = B[k * ldb + j] or B[j * ldb + k]
  const profiler::Region region("gemm.pack");
#pragma omp parallel for schedule(static) firstprivate(region)
  for (int64_t jp = first_packed; jp < panels; ++jp)
    for (int64_t k = 0; k < K; ++k)
      for (int jj = 0; jj < NR; ++jj) {
        const int64_t j = jp * NR + jj;
        Bp[(jp * K + k) * NR + jj] = j < N ? (trans_b ? B[j * ldb + k] : B[k * ldb + j]) : 0.f;
      }
  gemm_detail::GemmPlan p;
  p.M = M, p.N = N, p.K = K, p.A = A, p.lda = lda, p.trans_a = trans_a;
  p.B = B, p.ldb = ldb, p.direct = direct, p.Bp = Bp, p.alpha = alpha, p.beta = beta, p.C = C, p.ldc = ldc;
  if (avx512)
    gemm_detail::gemm_avx512(p);
  else
    gemm_detail::gemm_avx2(p);
  return true;
}

void gemm(bool trans_a, bool trans_b, int64_t M, int64_t N, int64_t K, float alpha, const float* A, int64_t lda,
          const float* B, int64_t ldb, float beta, float* C, int64_t ldc, Precision prec) {
  const double flops = 2.0 * double(M) * double(N) * double(K);
  profiler::add_flops(flops);
  const SerialIfSmall serial(flops);  // small products on one thread
  if (prec == Precision::bf16 && gemm_bf16(trans_a, trans_b, M, N, K, alpha, A, lda, B, ldb, beta, C, ldc)) return;
  gemm_simd(best_isa(), trans_a, trans_b, M, N, K, alpha, A, lda, B, ldb, beta, C, ldc);
}

}  // namespace genudc
