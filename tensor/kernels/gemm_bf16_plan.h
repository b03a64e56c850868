// Internal to the bf16 GEMM (gemm_bf16.cpp -> gemm_avx512bf16.cpp): the packed problem. Both operands
// are bf16 pairs along K (two bf16 in 32 bits, the lower k in the low half), K padded to an even KP
// with zeros, so one vdpbf16ps multiplies 2 k by 16 columns.
#pragma once
#include <cstdint>

namespace genudc::gemm_detail {

constexpr int kBf16Panel = 32;  // NR: columns per packed B panel (2 vectors of 16)
constexpr int kBf16Rows = 12;   // MR: rows per register tile at most

struct GemmBf16Plan {
  int64_t M = 0, N = 0, K2 = 0;    // K2 = KP / 2 pairs
  const uint32_t* Ap = nullptr;    // (M, K2): Ap[i][kk] = (op(A)[i][2kk], op(A)[i][2kk + 1])
  const uint32_t* Bp = nullptr;    // (panels, K2, NR): Bp[jp][kk][jj] = (op(B)[2kk][j], op(B)[2kk + 1][j]), j = jp NR + jj
  float alpha = 1.f, beta = 0.f;
  float* C = nullptr;  // (M, N), row stride ldc
  int64_t ldc = 0;
};

// C = alpha A B + beta C, one task per (panel, row tile) in parallel.
void gemm_avx512bf16(const GemmBf16Plan& p);
// The same tasks one at a time, on the calling thread (the pointwise conv3d's bf16 drivers,
// conv3d_pointwise_bf16.cpp, which pack B per task): gemm_avx512bf16(p) is task(p, t) for every t <
// bf16_tasks(p), row tile t % row tiles of panel t / row tiles; a C tile gets the same bits either way.
// Row tiles of equal height (at most kBf16Rows): M = 16 gives 8 + 8 rows, not 12 + 4, which on a single
// panel (the pointwise conv3d's weight gradient: M = Cout, N = Cin) is the two threads' whole work.
inline int64_t bf16_row_tiles(const GemmBf16Plan& p) { return (p.M + kBf16Rows - 1) / kBf16Rows; }
inline int64_t bf16_tasks(const GemmBf16Plan& p) { return (p.N + kBf16Panel - 1) / kBf16Panel * bf16_row_tiles(p); }
void gemm_avx512bf16_task(const GemmBf16Plan& p, int64_t t);

// The packers of gemm_bf16.cpp (baseline flags; bf16.h's rounding), one piece each, for any thread:
// row i of Ap (K2 pairs of op(A)[i][.], op(A)[i][k] = A[i * lda + k], or A[k * lda + i] if trans_a);
void pack_a_row(bool trans_a, int64_t K, const float* A, int64_t lda, int64_t K2, int64_t i, uint32_t* Ap);
// all of Bp (panels, K2, NR) for op(B)[k][j] = B[k * ldb + j], zero past N: gemm_bf16's B pack (the same
// bits), 16 columns at a time with AVX-512 (gemm_avx512bf16.cpp; the pointwise conv3d's per-task chunks,
// where the AVX2 pairs took as long as the products at 64 output channels);
void pack_b_avx512bf16(int64_t N, int64_t K, const float* B, int64_t ldb, int64_t K2, uint32_t* Bp);
// block t = (panel, 8 pairs) of Bp for op(B)[k][j] = B[j * ldb + k], bf16_b_transposed_blocks(N, K2) of them.
inline int64_t bf16_b_transposed_blocks(int64_t N, int64_t K2) { return (N + kBf16Panel - 1) / kBf16Panel * ((K2 + 7) / 8); }
void pack_b_transposed_block(int64_t N, int64_t K, const float* B, int64_t ldb, int64_t K2, int64_t t, uint32_t* Bp);

}  // namespace genudc::gemm_detail
