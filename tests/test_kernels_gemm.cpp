// SIMD GEMM (both ISAs) against the reference: row and column tails below / at / above the register
// tile, all four transpose combinations, strided leading dimensions, beta 0 over NaN, beta != 0; every
// benchmarked shape (bench/op_shapes.h).
#include <catch2/catch.hpp>

#include <cmath>
#include <vector>

#include "bench/op_shapes.h"
#include "tensor/cpu.h"
#include "tensor/kernels/gemm.h"
#include "test_kernels_util.h"

using namespace genudc;
using namespace genudc::testing;

namespace {

// `strided`: rows of A, B and C padded by 3, 2 and 5 elements (else dense).
void check_gemm(Isa isa, bool ta, bool tb, int64_t M, int64_t N, int64_t K, float beta, bool strided, Rng& rng) {
  INFO(isa_name(isa) << " M" << M << " N" << N << " K" << K << " ta" << ta << " tb" << tb << " beta " << beta);
  const int64_t lda = (ta ? M : K) + (strided ? 3 : 0), ldb = (tb ? K : N) + (strided ? 2 : 0);
  const int64_t ldc = N + (strided ? 5 : 0);
  const auto A = random_vec<float>((ta ? K : M) * lda, rng);
  const auto Bm = random_vec<float>((tb ? N : K) * ldb, rng);
  auto C0 = random_vec<float>(M * ldc, rng);
  if (beta == 0.f)
    for (auto& e : C0) e = NAN;
  auto C_ref = C0, C = C0;
  gemm_ref<float>(ta, tb, M, N, K, 1.5f, A.data(), lda, Bm.data(), ldb, beta, C_ref.data(), ldc);
  gemm_simd(isa, ta, tb, M, N, K, 1.5f, A.data(), lda, Bm.data(), ldb, beta, C.data(), ldc);
  // the columns between N and ldc are not C's: they must be left exactly as they were
  bool padding_kept = true;
  for (int64_t i = 0; i < M; ++i)
    for (int64_t j = N; j < ldc; ++j) {
      const float was = C0[i * ldc + j], now = C[i * ldc + j];
      padding_kept = padding_kept && (std::isnan(was) ? std::isnan(now) : now == was);
      C[i * ldc + j] = C_ref[i * ldc + j] = 0.f;
    }
  CHECK(padding_kept);
  GENUDC_CHECK_CLOSE(C, C_ref, 1e-5 * std::sqrt(double(K + 1)), 1e-5);
}

}  // namespace

TEST_CASE("kernels gemm: SIMD matches the reference over tails, transposes, strides, beta", "[kernels][gemm]") {
  Rng rng(21);
  struct Dims { int64_t M, N, K; };
  for (Isa isa : isas_here())
    for (const Dims d : {Dims{1, 1, 1}, Dims{5, 7, 3}, Dims{12, 32, 16}, Dims{13, 33, 17}, Dims{25, 70, 64},
                         Dims{6, 16, 0}, Dims{37, 15, 129}})
      for (int ta = 0; ta < 2; ++ta)
        for (int tb = 0; tb < 2; ++tb)
          for (float beta : {0.f, 0.5f}) check_gemm(isa, ta, tb, d.M, d.N, d.K, beta, true, rng);
}

TEST_CASE("kernels gemm: every shape genudc bench ops measures, at full size, as it runs them", "[kernels][gemm]") {
  Rng rng(22);
  for (const auto& g : bench_gemm_shapes()) {
    INFO(g.name);
    const GemmShape s = g.shape;
    for (Isa isa : isas_here()) {  // forward C = A B, then gA += gC B^T and gB += A^T gC, dense
      check_gemm(isa, false, false, s.M, s.N, s.K, 0.f, false, rng);
      check_gemm(isa, false, true, s.M, s.K, s.N, 1.f, false, rng);
      check_gemm(isa, true, false, s.K, s.N, s.M, 1.f, false, rng);
    }
  }
}
