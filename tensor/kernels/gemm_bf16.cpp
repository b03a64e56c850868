// bf16 GEMM dispatcher (baseline flags): rounds op(A) and op(B) to bf16 pairs along K into
// caching-allocator buffers (gemm_bf16_plan.h) and runs the vdpbf16ps driver (gemm_avx512bf16.cpp).
#include <algorithm>

#include "bf16.h"
#include "gemm.h"
#include "gemm_bf16_plan.h"
#include "tensor/cpu.h"
#include "tensor/profiler.h"
#include "tensor/tensor.h"

namespace genudc {

using gemm_detail::kBf16Panel;

namespace {

uint32_t* pairs_in(Tensor& t) { return reinterpret_cast<uint32_t*>(t.data()); }  // 4-byte items

// Ap (M, K2) pairs of op(A)[i][k], op(A)[i][k] = A[i * lda + k] or A[k * lda + i].
void pack_a(bool trans_a, int64_t M, int64_t K, const float* A, int64_t lda, int64_t K2, uint32_t* Ap) {
#pragma omp parallel for schedule(static)
  for (int64_t i = 0; i < M; ++i) {
    uint32_t* dst = Ap + i * K2;
    if (!trans_a) {  // a row is pairs already: k even in the low half (little endian)
      bf16_from_float(A + i * lda, K, reinterpret_cast<uint16_t*>(dst));
      if (K & 1) reinterpret_cast<uint16_t*>(dst)[K] = 0;
      continue;
    }
    for (int64_t kk = 0; kk < K2; ++kk) {
      const int64_t k = 2 * kk;
      dst[kk] = bf16_pair(A[k * lda + i], k + 1 < K ? A[(k + 1) * lda + i] : 0.f);
    }
  }
}

// Bp (panels, K2, NR) pairs of op(B)[k][j] = B[k * ldb + j]; zero past N.
void pack_b(int64_t N, int64_t K, const float* B, int64_t ldb, int64_t K2, uint32_t* Bp) {
  const int64_t panels = (N + kBf16Panel - 1) / kBf16Panel;
#pragma omp parallel for schedule(static)
  for (int64_t t = 0; t < panels * K2; ++t) {
    const int64_t jp = t / K2, kk = t % K2, k = 2 * kk, j0 = jp * kBf16Panel;
    const int64_t nr = std::min<int64_t>(kBf16Panel, N - j0);
    uint32_t* dst = Bp + t * kBf16Panel;
    bf16_pairs(B + k * ldb + j0, k + 1 < K ? B + (k + 1) * ldb + j0 : nullptr, nr, dst);
    std::fill(dst + nr, dst + kBf16Panel, 0u);
  }
}

// The same for op(B)[k][j] = B[j * ldb + k] (the pointwise conv3d's weight gradient, K = voxels): a
// row of B is pairs along k once rounded, so each task rounds kKBlock pairs of its panel's rows with
// the vector loop into a buffer in L1 and transposes them into (kk, jj) order. A scalar bf16_pair
// per item took 4-5x the time of the vector rounding.
void pack_b_transposed(int64_t N, int64_t K, const float* B, int64_t ldb, int64_t K2, uint32_t* Bp) {
  constexpr int64_t kKBlock = 64;  // pairs: the buffer is kBf16Panel x kKBlock items, 8 KiB
  const int64_t panels = (N + kBf16Panel - 1) / kBf16Panel, blocks = (K2 + kKBlock - 1) / kKBlock;
#pragma omp parallel for schedule(static)
  for (int64_t t = 0; t < panels * blocks; ++t) {
    const int64_t jp = t / blocks, kk0 = (t % blocks) * kKBlock, j0 = jp * kBf16Panel;
    const int64_t nr = std::min<int64_t>(kBf16Panel, N - j0), nkk = std::min(kKBlock, K2 - kk0);
    const int64_t nk = std::min(2 * nkk, K - 2 * kk0);  // floats of each row in this block
    uint32_t buf[kBf16Panel * kKBlock];  // buf[jj][kk]: row j0 + jj, pair kk0 + kk
    for (int64_t jj = 0; jj < nr; ++jj) {
      uint16_t* row = reinterpret_cast<uint16_t*>(buf + jj * kKBlock);  // k even in the low half
      bf16_from_float(B + (j0 + jj) * ldb + 2 * kk0, nk, row);
      if (nk & 1) row[nk] = 0;  // K odd: the last pair's missing partner
    }
    uint32_t* dst = Bp + (jp * K2 + kk0) * kBf16Panel;
    for (int64_t kk = 0; kk < nkk; ++kk) {
      for (int64_t jj = 0; jj < nr; ++jj) dst[kk * kBf16Panel + jj] = buf[jj * kKBlock + kk];
      std::fill(dst + kk * kBf16Panel + nr, dst + (kk + 1) * kBf16Panel, 0u);
    }
  }
}

}  // namespace

bool gemm_bf16(bool trans_a, bool trans_b, int64_t M, int64_t N, int64_t K, float alpha, const float* A, int64_t lda,
               const float* B, int64_t ldb, float beta, float* C, int64_t ldc) {
  if (!has_avx512_bf16()) return false;
  if (M <= 0 || N <= 0) return true;
  const int64_t K2 = (K + 1) / 2, panels = (N + kBf16Panel - 1) / kBf16Panel;
  Tensor ap = Tensor::empty(Shape{std::max<int64_t>(1, M * K2)});
  Tensor bp = Tensor::empty(Shape{std::max<int64_t>(1, panels * K2 * kBf16Panel)});
  {
    const profiler::Region region("gemm.bf16.pack");
    pack_a(trans_a, M, K, A, lda, K2, pairs_in(ap));
    if (trans_b)
      pack_b_transposed(N, K, B, ldb, K2, pairs_in(bp));
    else
      pack_b(N, K, B, ldb, K2, pairs_in(bp));
  }
  gemm_detail::GemmBf16Plan p;
  p.M = M, p.N = N, p.K2 = K2, p.Ap = pairs_in(ap), p.Bp = pairs_in(bp);
  p.alpha = alpha, p.beta = beta, p.C = C, p.ldc = ldc;
  gemm_detail::gemm_avx512bf16(p);
  return true;
}

}  // namespace genudc
