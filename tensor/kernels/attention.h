// Scaled dot-product attention kernels, channel-major as NCDHW gives them:
// q, k, v, o: (B, Dh, T) contiguous, B = N * heads, Dh = channels per head, T = tokens (D*H*W).
// o[b, :, i] = sum_j softmax_j(scale * q[b, :, i] . k[b, :, j]) v[b, :, j].
// fwd OVERWRITES o and lse (B, T): lse[b, i] = log sum_j exp(scale * q_i . k_j), saved for backward.
// bwd ACCUMULATES into gq, gk, gv. The fast kernels never build the T x T matrix (online softmax).
#pragma once
#include <cstdint>

#include "tensor/cpu.h"
#include "tensor/precision.h"

namespace genudc {

struct AttentionShape {
  int B, Dh, T;
  float scale;  // usually 1/sqrt(Dh)
  double flops_fwd() const { return 4.0 * B * double(T) * T * Dh; }
};

// Precision::bf16 runs the bf16 kernels below where the CPU has them and attention_bf16_preferred, fp32
// elsewhere.
void attention_fwd(const AttentionShape& s, const float* q, const float* k, const float* v, float* o, float* lse,
                   Precision prec = Precision::fp32);
void attention_bwd(const AttentionShape& s, const float* q, const float* k, const float* v, const float* o,
                   const float* lse, const float* go, float* gq, float* gk, float* gv, Precision prec = Precision::fp32);

// The fused SIMD kernels for one ISA (what the entry points run for best_isa()); false = refused.
bool attention_fwd_simd(Isa isa, const AttentionShape& s, const float* q, const float* k, const float* v, float* o,
                        float* lse);
bool attention_bwd_simd(Isa isa, const AttentionShape& s, const float* q, const float* k, const float* v,
                        const float* o, const float* lse, const float* go, float* gq, float* gk, float* gv);

// The bf16 kernels (AVX512-BF16 vdpbf16ps, attention_bf16_simd.h), same contracts: q, k, v, go and the
// softmax's P and dS rounded to bf16 for the products, fp32 accumulation, softmax, lse and outputs.
// False, touching nothing, without AVX512-BF16 (has_avx512_bf16, bf16.h).
bool attention_fwd_bf16(const AttentionShape& s, const float* q, const float* k, const float* v, float* o, float* lse);
bool attention_bwd_bf16(const AttentionShape& s, const float* q, const float* k, const float* v, const float* o,
                        const float* lse, const float* go, float* gq, float* gk, float* gv);

// The measured rule (1 thread, CPU time, fp32 / bf16 forward | backward; docs/kernels.md "Session 10: bf16
// dispatch on small shapes"): up to kAttnSmallBlock tokens the fp32 kernel's single small block beat the
// bf16 one's padded 96-token blocks (0.52x | 0.58x at 64 tokens, 16 x 32 channels; 0.56x | 0.55x at 64 x
// 64), and ties with its 64-token block since session 15 (about 1.0x at 64 x 64, B 64); at 16 channels a
// head the bf16 pairs are too few (0.93x | 0.88x at 250 tokens). Bf16 wins from 512 tokens (1.08x | 1.13x
// at 32 channels, 1.26x | 1.33x at 64; session 15, 2 threads: 1.57x fwd, 1.60x fwd+bwd at 32) and ties at 128
// (0.98x | 0.99x).
bool attention_bf16_preferred(const AttentionShape& s);

template <class T>
void attention_fwd_ref(const AttentionShape& s, const T* q, const T* k, const T* v, T* o, T* lse);
template <class T>
void attention_bwd_ref(const AttentionShape& s, const T* q, const T* k, const T* v, const T* o, const T* lse,
                       const T* go, T* gq, T* gk, T* gv);

}  // namespace genudc
