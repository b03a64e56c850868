// The optimizer's element-wise work over one contiguous range (nn/adamw.cpp cuts the parameters into
// chunks): the gradient-clipping scale, AdamW and the EMA of the updated parameter, fused into one
// pass (P, M, V, G, S read once; P, M, V, S written once). Per element:
//   g = G * grad_scale                              (clip_grad_norm's scaling; 1 = none)
//   P = P * decay                                   (decoupled weight decay, rounded to float)
//   M = fma(M, beta1, (1 - beta1) * g)
//   V = fma(V, beta2, ((1 - beta2) * g) * g)
//   P = P + (neg_step * M) / (sqrt(V) / bias2_sqrt + eps)
//   S = fma(ema_decay, S, (1 - ema_decay) * P)       (S == nullptr: no EMA)
// Exactly these float operations, fused only where written (the .cpp is built without FP
// contraction): they are the operations the separate passes compiled to before this kernel, so the
// bits did not change. adamw_update runs 8 lanes of AVX2 (the build baseline) and the scalar
// reference on the tail; adamw_update_ref is the readable scalar reference it is tested against.
#pragma once
#include <cstdint>

namespace genudc::nn {

struct AdamWScalars {
  float grad_scale = 1.f, decay = 1.f, beta1 = 0.f, one_minus_b1 = 1.f, beta2 = 0.f, one_minus_b2 = 1.f;
  float bias2_sqrt = 1.f, neg_step = 0.f, eps = 0.f;
  float ema_decay = 1.f;  // used only with S
};

// P, M, V, S (n) updated in place from G (n); S may be nullptr.
void adamw_update(const AdamWScalars& k, float* P, float* M, float* V, const float* G, float* S, int64_t n);
void adamw_update_ref(const AdamWScalars& k, float* P, float* M, float* V, const float* G, float* S, int64_t n);

// S = fma(d, S, (1 - d) * P): the EMA alone (parameters without a gradient, Ema::update).
void ema_blend(float d, const float* P, float* S, int64_t n);
void ema_blend_ref(float d, const float* P, float* S, int64_t n);

// sum of G[j]^2 (j < n) in double: kSquareLanes partial sums, lane l taking the j = l mod kSquareLanes (exact
// products, fma), added in lane order; sum_squares_ref is its scalar reference (the same bits). AVX2: 8
// independent chains of 4 doubles. The `omp simd reduction` loop before it (one chain of a vector's width, its
// order the compiler's) was latency-bound: 42M floats in 16384-float chunks, 1 thread 6.4-6.7 -> 4.2-4.3 ms,
// 2 threads (with grad_norm's schedule, nn/adamw.cpp) 3.2 -> 2.2-2.3 ms (SCHED_FIFO bursts, far state;
// docs/kernels.md "Session 18: the weight packs and the optimizer passes"). A new order: new norm bits.
constexpr int kSquareLanes = 32;
double sum_squares(const float* G, int64_t n);
double sum_squares_ref(const float* G, int64_t n);

}  // namespace genudc::nn
