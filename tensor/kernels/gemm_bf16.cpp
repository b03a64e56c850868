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

// Item t = (panel, pair) of Bp (panels, K2, NR) for op(B)[k][j] = B[k * ldb + j], zero past N.
void pack_b_item(int64_t N, int64_t K, const float* B, int64_t ldb, int64_t K2, int64_t t, uint32_t* Bp) {
  const int64_t jp = t / K2, kk = t % K2, k = 2 * kk, j0 = jp * kBf16Panel;
  const int64_t nr = std::min<int64_t>(kBf16Panel, N - j0);
  uint32_t* dst = Bp + t * kBf16Panel;
  bf16_pairs(B + k * ldb + j0, k + 1 < K ? B + (k + 1) * ldb + j0 : nullptr, nr, dst);
  std::fill(dst + nr, dst + kBf16Panel, 0u);
}
}  // namespace

namespace gemm_detail {

void pack_a_row(bool trans_a, int64_t K, const float* A, int64_t lda, int64_t K2, int64_t i, uint32_t* Ap) {
  uint32_t* dst = Ap + i * K2;
  if (!trans_a) {  // a row is pairs already: k even in the low half (little endian)
    bf16_from_float(A + i * lda, K, reinterpret_cast<uint16_t*>(dst));
    if (K & 1) reinterpret_cast<uint16_t*>(dst)[K] = 0;
    return;
  }
  for (int64_t kk = 0; kk < K2; ++kk) {
    const int64_t k = 2 * kk;
    dst[kk] = bf16_pair(A[k * lda + i], k + 1 < K ? A[(k + 1) * lda + i] : 0.f);
  }
}

// A row of B is pairs along k, so 8 rows x 8 pairs at a time are rounded and transposed in registers
// (bf16_pairs_8x8_transposed); the edges of the panel one item at a time. The item-by-item loop took
// 70 % of a bf16 1x1 32->16 32^3 backward-weights call (perf, 1 thread).
void pack_b_transposed_block(int64_t N, int64_t K, const float* B, int64_t ldb, int64_t K2, int64_t t, uint32_t* Bp) {
  constexpr int64_t NR = kBf16Panel;
  const int64_t blocks = (K2 + 7) / 8;
  const int64_t jp = t / blocks, kk0 = (t % blocks) * 8, j0 = jp * NR;
  const int64_t nr = std::min(NR, N - j0), nkk = std::min<int64_t>(8, K2 - kk0);
  uint32_t* dst = Bp + (jp * K2 + kk0) * NR;  // dst[kk * NR + jj]: pair kk0 + kk of row j0 + jj
  for (int64_t jj0 = 0; jj0 < NR; jj0 += 8) {
    if (jj0 + 8 <= nr && 2 * kk0 + 16 <= K) {
      bf16_pairs_8x8_transposed(B + (j0 + jj0) * ldb + 2 * kk0, ldb, dst + jj0, NR);
      continue;
    }
    for (int64_t kk = 0; kk < nkk; ++kk)
      for (int64_t jj = jj0; jj < jj0 + 8; ++jj) {
        const int64_t k = 2 * (kk0 + kk);
        const float* b = B + (j0 + jj) * ldb;
        dst[kk * NR + jj] = jj < nr ? bf16_pair(b[k], k + 1 < K ? b[k + 1] : 0.f) : 0u;
      }
  }
}

}  // namespace gemm_detail

bool gemm_bf16(bool trans_a, bool trans_b, int64_t M, int64_t N, int64_t K, float alpha, const float* A, int64_t lda,
               const float* B, int64_t ldb, float beta, float* C, int64_t ldc) {
  if (!has_avx512_bf16()) return false;
  if (M <= 0 || N <= 0) return true;
  const int64_t K2 = (K + 1) / 2, panels = (N + kBf16Panel - 1) / kBf16Panel;
  Tensor ap = Tensor::empty(Shape{std::max<int64_t>(1, M * K2)});
  Tensor bp = Tensor::empty(Shape{std::max<int64_t>(1, panels * K2 * kBf16Panel)});
  {
    const profiler::Region region("gemm.bf16.pack");
    uint32_t *a_pairs = pairs_in(ap), *b_pairs = pairs_in(bp);
#pragma omp parallel for schedule(static)
    for (int64_t i = 0; i < M; ++i) gemm_detail::pack_a_row(trans_a, K, A, lda, K2, i, a_pairs);
    if (trans_b) {
      const int64_t blocks = gemm_detail::bf16_b_transposed_blocks(N, K2);
#pragma omp parallel for schedule(static)
      for (int64_t t = 0; t < blocks; ++t) gemm_detail::pack_b_transposed_block(N, K, B, ldb, K2, t, b_pairs);
    } else {
#pragma omp parallel for schedule(static)
      for (int64_t t = 0; t < panels * K2; ++t) pack_b_item(N, K, B, ldb, K2, t, b_pairs);
    }
  }
  gemm_detail::GemmBf16Plan p;
  p.M = M, p.N = N, p.K2 = K2, p.Ap = pairs_in(ap), p.Bp = pairs_in(bp);
  p.alpha = alpha, p.beta = beta, p.C = C, p.ldc = ldc;
  gemm_detail::gemm_avx512bf16(p);
  return true;
}

}  // namespace genudc
