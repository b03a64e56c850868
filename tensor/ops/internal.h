// Helpers shared by the op files (not part of the public API).
#pragma once
#include <array>
#include <cstdint>
#include <vector>

#include "../tensor.h"

namespace genudc {

// Loops shorter than this run on one thread (OpenMP start-up costs more than the work). On a combined
// `parallel for simd` the condition is written `if (parallel: ...)`: a bare `if` applies to the simd
// construct too, and GCC then compiles the short loops scalar (session 16, docs/kernels.md).
constexpr int64_t kParallelGrain = 32768;

// Broadcast geometry of a binary op, coalesced: adjacent dims merge when both operands walk them
// contiguously (or both broadcast them), so (N, C, D, H, W) + (1, C, 1, 1, 1) becomes 3 dims
// (N, C, D*H*W) with b strides (0, 1, 0). Strides are in elements of contiguous operands, 0 = broadcast.
struct BroadcastGeom {
  Shape out;                       // numpy-style broadcast result
  int rank = 0;                    // coalesced rank (1..5)
  std::array<int64_t, kMaxRank> ext{}, sa{}, sb{};
};
// Throws std::invalid_argument "<op>: shapes (a) and (b) do not match" when not broadcastable.
BroadcastGeom broadcast_geometry(const char* op, const Shape& a, const Shape& b);

// g broadcast to `shape` as a new contiguous tensor (the backward of a sum). No autograd.
Tensor expand_to(const Tensor& g, const Shape& shape);

// sum_{i < n} term(i) in double with a fixed partition into chunks and a fixed combine order, so
// the bits do not depend on the thread count.
template <class Term>
double chunked_sum(int64_t n, Term term) {
  constexpr int64_t kChunk = 16384;
  const int64_t chunks = (n + kChunk - 1) / kChunk;
  std::vector<double> part(size_t(chunks > 0 ? chunks : 1), 0.0);
#pragma omp parallel for schedule(static) if (n > kParallelGrain)
  for (int64_t c = 0; c < chunks; ++c) {
    const int64_t lo = c * kChunk, hi = n < lo + kChunk ? n : lo + kChunk;
    double s = 0;
#pragma omp simd reduction(+ : s)
    for (int64_t i = lo; i < hi; ++i) s += term(i);
    part[size_t(c)] = s;
  }
  double s = 0;
  for (int64_t c = 0; c < chunks; ++c) s += part[size_t(c)];
  return s;
}
inline double deterministic_sum(const float* x, int64_t n) {
  return chunked_sum(n, [x](int64_t i) { return double(x[i]); });
}

// Normalises a possibly negative dim against `rank`; throws naming `op`.
int normalize_dim(const char* op, int dim, int rank);

}  // namespace genudc
