// Internal to the attention kernels: the padded, blocked problem the SIMD drivers (attention_simd.h)
// run. Tokens are padded to Tpad (a multiple of kAttnBlock) and channels to Dpad (a multiple of
// the vector width) with zeros; padded keys are masked out of the softmax, padded queries ignored.
#pragma once
#include <cstdint>

namespace genudc::attention_detail {

constexpr int kAttnBlock = 96;  // queries per query block = keys per key block
// 64-token blocks where they pad fewer tokens (attention_fast.cpp padded_dims): 64 tokens (the 4^3
// latent) not padded to 96 (2.25x the products), 512 (8^3) not to 576. The plan's blk says which; the
// drivers are instantiated for both.
constexpr int kAttnSmallBlock = 64;

struct AttnPlan {
  int B = 0, T = 0, Tpad = 0, Dpad = 0;
  int blk = kAttnBlock;  // tokens per block: kAttnBlock or kAttnSmallBlock
  float scale = 1.f;
  // channel-major in token blocks (B, Tpad / kAttnBlock, Dpad, kAttnBlock) and token-major
  // (B, Tpad, Dpad) padded copies
  const float *q = nullptr, *k = nullptr, *v = nullptr, *go = nullptr;
  const float *qt = nullptr, *kt = nullptr, *got = nullptr, *vt = nullptr;
  // forward outputs: ot (B, Tpad, Dpad) token-major, lse (B, Tpad)
  float* ot = nullptr;
  float* lse_out = nullptr;
  // backward inputs (B, Tpad): lse (+inf on padded queries), delta = sum_d go * o
  const float *lse = nullptr, *delta = nullptr;
  // backward outputs, token-major (B, Tpad, Dpad): dkt, dvt owned per key block, written by its first
  // query block; dqt_priv one copy per thread (threads, B, Tpad, Dpad), zeroed by the caller, summed by
  // it in thread order, or with bwd_per_batch (one task per b) a single copy, written by key block 0
  float *dkt = nullptr, *dvt = nullptr, *dqt_priv = nullptr;
  bool bwd_per_batch = false;
  float* scratch = nullptr;  // per thread: scratch_floats
  int64_t scratch_floats = 0;
  // bf16 only (attention_bf16_simd.h): the same copies as bf16 pairs (two bf16 in 32 bits, the lower
  // index in the low half). Channel pairs (B, Tpad / blk, Dpad / 2, blk) of q, k, v, go; token pairs
  // (B, Tpad / 2, Dpad) of qt, kt, vt, got. Per-thread pair buffers for P and dS.
  const uint32_t *qp = nullptr, *kp = nullptr, *vp = nullptr, *gop = nullptr;
  const uint32_t *qtp = nullptr, *ktp = nullptr, *vtp = nullptr, *gotp = nullptr;
  uint32_t* pair_scratch = nullptr;  // per thread: pair_scratch_items
  int64_t pair_scratch_items = 0;
};

inline int64_t attention_scratch_floats(int Dpad, int blk) {
  return 2 * int64_t(blk) * blk + 2 * int64_t(blk) * Dpad + 4 * blk;
}
constexpr int64_t kAttnPairScratchItems = 2 * int64_t(kAttnBlock) * kAttnBlock;
void attention_fwd_avx512(const AttnPlan& p);
void attention_fwd_avx512bf16(const AttnPlan& p);
void attention_bwd_avx512bf16(const AttnPlan& p);
void attention_fwd_avx2(const AttnPlan& p);
void attention_bwd_avx512(const AttnPlan& p);
void attention_bwd_avx2(const AttnPlan& p);

}  // namespace genudc::attention_detail
