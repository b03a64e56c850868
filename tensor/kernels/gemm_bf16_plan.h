// Internal to the bf16 GEMM (gemm_bf16.cpp -> gemm_avx512bf16.cpp): the packed problem. Both operands
// are bf16 pairs along K (two bf16 in 32 bits, the lower k in the low half), K padded to an even KP
// with zeros, so one vdpbf16ps multiplies 2 k by 16 columns.
#pragma once
#include <cstdint>

namespace genudc::gemm_detail {

constexpr int kBf16Panel = 32;  // NR: columns per packed B panel (2 vectors of 16)

struct GemmBf16Plan {
  int64_t M = 0, N = 0, K2 = 0;    // K2 = KP / 2 pairs
  const uint32_t* Ap = nullptr;    // (M, K2): Ap[i][kk] = (op(A)[i][2kk], op(A)[i][2kk + 1])
  const uint32_t* Bp = nullptr;    // (panels, K2, NR): Bp[jp][kk][jj] = (op(B)[2kk][j], op(B)[2kk + 1][j]), j = jp NR + jj
  float alpha = 1.f, beta = 0.f;
  float* C = nullptr;  // (M, N), row stride ldc
  int64_t ldc = 0;
};

void gemm_avx512bf16(const GemmBf16Plan& p);

}  // namespace genudc::gemm_detail
