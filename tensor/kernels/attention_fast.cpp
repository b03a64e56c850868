// Attention dispatcher: zero-padded channel-major and token-major copies of the operands (from the
// caching allocator), the SIMD drivers for the best ISA (or the bf16 ones: the copies then also as bf16
// pairs), and the transposing write-back.
#include <omp.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <vector>

#include "attention.h"
#include "attention_plan.h"
#include "bf16.h"
#include "tensor/cpu.h"
#include "tensor/profiler.h"
#include "tensor/tensor.h"
#include "transpose8.h"

namespace genudc {

using attention_detail::AttnPlan;
using attention_detail::kAttnBlock;

namespace {

struct Padded {
  int B, Dh, T, Dpad, Tpad, blk;  // blk: tokens per block (attention_plan.h)
  int64_t floats() const { return int64_t(B) * Dpad * Tpad; }
};

int round_up(int n, int m) { return (n + m - 1) / m * m; }

// Tokens per block (attention_plan.h): fp32 64 up to 64 tokens, else 96; bf16 the one that pads fewer
// tokens, ties to 96 (1 thread, CPU time, bf16 attention_512tok_c32_b64: 64-token blocks, 512 tokens
// unpadded instead of 576, fwd 18.4 -> 16.5 ms, fwd+bwd 54.8 -> 48.2 ms; attention_4096tok_c64 ties:
// fwd 18.3 / 18.3, fwd+bwd 54.4 / 53.7 ms at 96 / 64).
Padded padded_dims(const AttentionShape& s, bool avx512, bool bf16) {
  using attention_detail::kAttnSmallBlock;
  const int VB = avx512 ? 16 : 8;
  const int blk = (bf16 ? round_up(s.T, kAttnSmallBlock) < round_up(s.T, kAttnBlock) : s.T <= kAttnSmallBlock)
                      ? kAttnSmallBlock
                      : kAttnBlock;
  return {s.B, s.Dh, s.T, round_up(s.Dh, VB), round_up(s.T, blk), blk};
}

// The copies below are orphaned `omp for nowait` loops: called inside one `omp parallel` region they
// share it (one fork for all the copies of a call), outside one they run on the calling thread. Each
// writes every element of its destination, the padding as zeros (no separate zero fill).

// src (B, Dh, T) -> channel-major in token blocks (B, Tpad / blk, Dpad, blk), zeros in the
// padding. (A plain (Dpad, Tpad) plane would put the channel rows of a block 4 * Tpad bytes apart:
// with Tpad = 4096 they all fall in the same L1 sets.)
void channel_major_into(const Padded& d, const float* src, float* dst) {
  const int blocks = d.Tpad / d.blk;
#pragma omp for collapse(2) schedule(static) nowait
  for (int b = 0; b < d.B; ++b)
    for (int c = 0; c < d.Dpad; ++c)
      for (int blk = 0; blk < blocks; ++blk) {
        float* out = dst + ((int64_t(b) * blocks + blk) * d.Dpad + c) * d.blk;
        const int n = c < d.Dh ? std::max(0, std::min(d.blk, d.T - blk * d.blk)) : 0;
        for (int i = 0; i < n; ++i) out[i] = src[(int64_t(b) * d.Dh + c) * d.T + int64_t(blk) * d.blk + i];
        for (int i = n; i < d.blk; ++i) out[i] = 0.f;
      }
}

// src (B, Dh, T) -> token-major (B, Tpad, Dpad), zeros in the padding. Eight tokens at a time: 8 x 8
// register transposes (transpose8.h) where the channels and tokens come in whole tiles, else scalar.
void token_major_into(const Padded& d, const float* src, float* dst) {
  const bool tiles = d.Dh % 8 == 0 && d.T % 8 == 0;
#pragma omp for collapse(2) schedule(static) nowait
  for (int b = 0; b < d.B; ++b)
    for (int i0 = 0; i0 < d.Tpad; i0 += 8) {  // Tpad is a multiple of 8
      float* out = dst + (int64_t(b) * d.Tpad + i0) * d.Dpad;  // (8, Dpad)
      const float* in = src + int64_t(b) * d.Dh * d.T;         // (Dh, T)
      int c_done = 0;
      if (tiles && i0 < d.T) {
        for (int c0 = 0; c0 < d.Dh; c0 += 8) {
          __m256 r[8];
          for (int k = 0; k < 8; ++k) r[k] = _mm256_loadu_ps(in + int64_t(c0 + k) * d.T + i0);
          transpose8x8(r);  // r[j]: token i0 + j, channels c0 .. c0 + 7
          for (int j = 0; j < 8; ++j) _mm256_storeu_ps(out + int64_t(j) * d.Dpad + c0, r[j]);
        }
        c_done = d.Dh;
      }
      for (int j = 0; j < 8; ++j) {
        const int i = i0 + j, n = i < d.T ? d.Dh : 0;
        for (int c = c_done; c < n; ++c) out[int64_t(j) * d.Dpad + c] = in[int64_t(c) * d.T + i];
        for (int c = std::max(n, c_done); c < d.Dpad; ++c) out[int64_t(j) * d.Dpad + c] = 0.f;
      }
    }
}

// dst (B, Dh, T) (+)= the sum of the token-major copies src[0..n) (B, Tpad, Dpad), added in order
void add_from_token_major(const Padded& d, const float* const* src, int n, float* dst, bool accumulate) {
#pragma omp for collapse(2) schedule(static) nowait
  for (int b = 0; b < d.B; ++b)
    for (int c = 0; c < d.Dh; ++c)
      for (int i = 0; i < d.T; ++i) {
        float& out = dst[(int64_t(b) * d.Dh + c) * d.T + i];
        const int64_t e = (int64_t(b) * d.Tpad + i) * d.Dpad + c;
        float v = accumulate ? out + src[0][e] : src[0][e];
        for (int s = 1; s < n; ++s) v += src[s][e];
        out = v;
      }
}

// The bf16 pairs of a padded copy seen as (rows, cols), rows even: dst[r2][c] = (src[2 r2][c],
// src[2 r2 + 1][c]): channel pairs of a channel-major copy (rows = channels), token pairs of a
// token-major one (rows = tokens). Kept alive in `keep`.
const uint32_t* row_pairs(const Tensor& src, int64_t cols, std::vector<Tensor>& keep) {
  const int64_t rows = src.numel() / cols;
  keep.push_back(Tensor::empty(Shape{std::max<int64_t>(1, rows / 2 * cols)}));
  uint32_t* dst = reinterpret_cast<uint32_t*>(keep.back().data());
  const float* s = src.data();
#pragma omp parallel for schedule(static)
  for (int64_t r2 = 0; r2 < rows / 2; ++r2) bf16_pairs(s + 2 * r2 * cols, s + (2 * r2 + 1) * cols, cols, dst + r2 * cols);
  return dst;
}

AttnPlan base_plan(const AttentionShape& s, const Padded& d, bool bf16, Tensor& scratch, Tensor& pair_scratch) {
  AttnPlan p;
  p.B = s.B, p.T = s.T, p.Tpad = d.Tpad, p.Dpad = d.Dpad, p.scale = s.scale;
  p.blk = d.blk;
  p.scratch_floats = attention_detail::attention_scratch_floats(d.Dpad, d.blk);
  scratch = Tensor::empty(Shape{p.scratch_floats * omp_get_max_threads()});
  p.scratch = scratch.data();
  if (bf16) {
    p.pair_scratch_items = attention_detail::kAttnPairScratchItems;
    pair_scratch = Tensor::empty(Shape{p.pair_scratch_items * omp_get_max_threads()});
    p.pair_scratch = reinterpret_cast<uint32_t*>(pair_scratch.data());
  }
  return p;
}

bool run_fwd(Isa isa, bool bf16, const AttentionShape& s, const float* q, const float* k, const float* v, float* o,
             float* lse) {
  if (s.B <= 0 || s.Dh <= 0 || s.T <= 0) return false;
  const bool avx512 = isa == Isa::avx512;
  const Padded d = padded_dims(s, avx512, bf16);
  Tensor scratch, pair_scratch, qc = Tensor::empty(Shape{d.floats()}), kc = Tensor::empty(Shape{d.floats()});
  Tensor vt = Tensor::empty(Shape{d.floats()});
  const profiler::Region span("attention.fwd.copies");  // a span per thread
#pragma omp parallel firstprivate(span)
  {
    channel_major_into(d, q, qc.data());
    channel_major_into(d, k, kc.data());
    token_major_into(d, v, vt.data());
  }
  Tensor ot = Tensor::empty(Shape{d.floats()}), lse_p = Tensor::empty(Shape{int64_t(d.B) * d.Tpad});
  AttnPlan p = base_plan(s, d, bf16, scratch, pair_scratch);
  p.q = qc.data(), p.k = kc.data(), p.vt = vt.data(), p.ot = ot.data(), p.lse_out = lse_p.data();
  std::vector<Tensor> keep;
  if (bf16) {
    p.qp = row_pairs(qc, d.blk, keep), p.kp = row_pairs(kc, d.blk, keep), p.vtp = row_pairs(vt, d.Dpad, keep);
    attention_detail::attention_fwd_avx512bf16(p);
  } else if (avx512) {
    attention_detail::attention_fwd_avx512(p);
  } else {
    attention_detail::attention_fwd_avx2(p);
  }
  const float* ot_src = ot.data();
  const profiler::Region span_out("attention.fwd.writeback");  // a span per thread
#pragma omp parallel firstprivate(span_out)
  add_from_token_major(d, &ot_src, 1, o, false);
  for (int b = 0; b < d.B; ++b)
    std::memcpy(lse + int64_t(b) * d.T, lse_p.data() + int64_t(b) * d.Tpad, sizeof(float) * d.T);
  return true;
}

}  // namespace

bool attention_fwd_simd(Isa isa, const AttentionShape& s, const float* q, const float* k, const float* v, float* o,
                        float* lse) {
  return run_fwd(isa, false, s, q, k, v, o, lse);
}
bool attention_fwd_bf16(const AttentionShape& s, const float* q, const float* k, const float* v, float* o, float* lse) {
  return has_avx512_bf16() && run_fwd(Isa::avx512, true, s, q, k, v, o, lse);
}

namespace {
bool run_bwd(Isa isa, bool bf16, const AttentionShape& s, const float* q, const float* k, const float* v, const float* o,
             const float* lse, const float* go, float* gq, float* gk, float* gv) {
  if (s.B <= 0 || s.Dh <= 0 || s.T <= 0) return false;
  const bool avx512 = isa == Isa::avx512;
  const Padded d = padded_dims(s, avx512, bf16);
  const int threads = omp_get_max_threads();
  // one task per b when that balances the threads: no per-thread dQ copies (attention_simd.h)
  const bool per_batch = d.B % threads == 0 || d.B >= 4 * threads;
  const int dq_copies = per_batch ? 1 : threads;
  auto buffer = [&](int64_t floats) { return Tensor::empty(Shape{floats}); };
  Tensor scratch, pair_scratch, qc = buffer(d.floats()), kc = buffer(d.floats()), vc = buffer(d.floats());
  Tensor goc = buffer(d.floats()), qt = buffer(d.floats()), kt = buffer(d.floats()), got = buffer(d.floats());
  Tensor lse_p = buffer(int64_t(d.B) * d.Tpad), delta = buffer(int64_t(d.B) * d.Tpad);
  Tensor dkt = buffer(d.floats()), dvt = buffer(d.floats()), dq_priv = buffer(d.floats() * dq_copies);
  float* lp = lse_p.data();
  float* dl = delta.data();
  const profiler::Region span("attention.bwd.copies");  // a span per thread
#pragma omp parallel firstprivate(span)
  {
    channel_major_into(d, q, qc.data());
    channel_major_into(d, k, kc.data());
    channel_major_into(d, v, vc.data());
    channel_major_into(d, go, goc.data());
    token_major_into(d, q, qt.data());
    token_major_into(d, k, kt.data());
    token_major_into(d, go, got.data());
    // lse padded with +inf (P = 0 on padded queries); delta[b, i] = sum_c go[b, c, i] * o[b, c, i]
#pragma omp for schedule(static) nowait
    for (int b = 0; b < d.B; ++b)
      for (int i = 0; i < d.Tpad; ++i) {
        lp[int64_t(b) * d.Tpad + i] = i < d.T ? lse[int64_t(b) * d.T + i] : INFINITY;
        float acc = 0.f;
        for (int c = 0; c < d.Dh && i < d.T; ++c) {
          const int64_t e = (int64_t(b) * d.Dh + c) * d.T + i;
          acc += go[e] * o[e];
        }
        dl[int64_t(b) * d.Tpad + i] = acc;
      }
    for (Tensor* t : {&dkt, &dvt, &dq_priv}) {  // the outputs start at zero
      float* x = t->data();
      const int64_t n = t->numel();
#pragma omp for schedule(static) nowait
      for (int64_t e = 0; e < n; ++e) x[e] = 0.f;
    }
  }
  AttnPlan p = base_plan(s, d, bf16, scratch, pair_scratch);
  p.q = qc.data(), p.k = kc.data(), p.v = vc.data(), p.go = goc.data();
  p.qt = qt.data(), p.kt = kt.data(), p.got = got.data(), p.lse = lp, p.delta = dl;
  p.dkt = dkt.data(), p.dvt = dvt.data(), p.dqt_priv = dq_priv.data(), p.bwd_per_batch = per_batch;
  std::vector<Tensor> keep;
  if (bf16) {
    p.qp = row_pairs(qc, d.blk, keep), p.kp = row_pairs(kc, d.blk, keep);
    p.vp = row_pairs(vc, d.blk, keep), p.gop = row_pairs(goc, d.blk, keep);
    p.qtp = row_pairs(qt, d.Dpad, keep), p.ktp = row_pairs(kt, d.Dpad, keep), p.gotp = row_pairs(got, d.Dpad, keep);
    attention_detail::attention_bwd_avx512bf16(p);
  } else if (avx512) {
    attention_detail::attention_bwd_avx512(p);
  } else {
    attention_detail::attention_bwd_avx2(p);
  }
  std::vector<const float*> dq_src(static_cast<size_t>(dq_copies));
  for (int c = 0; c < dq_copies; ++c) dq_src[size_t(c)] = dq_priv.data() + c * d.floats();
  const float *dk_src = dkt.data(), *dv_src = dvt.data();
  const profiler::Region span_out("attention.bwd.writeback");  // a span per thread
#pragma omp parallel firstprivate(span_out)
  {
    add_from_token_major(d, dq_src.data(), dq_copies, gq, true);  // the copies in thread order
    add_from_token_major(d, &dk_src, 1, gk, true);
    add_from_token_major(d, &dv_src, 1, gv, true);
  }
  return true;
}
}  // namespace

bool attention_bwd_simd(Isa isa, const AttentionShape& s, const float* q, const float* k, const float* v,
                        const float* o, const float* lse, const float* go, float* gq, float* gk, float* gv) {
  return run_bwd(isa, false, s, q, k, v, o, lse, go, gq, gk, gv);
}
bool attention_bwd_bf16(const AttentionShape& s, const float* q, const float* k, const float* v, const float* o,
                        const float* lse, const float* go, float* gq, float* gk, float* gv) {
  return has_avx512_bf16() && run_bwd(Isa::avx512, true, s, q, k, v, o, lse, go, gq, gk, gv);
}

bool attention_bf16_preferred(const AttentionShape& s) { return s.T > attention_detail::kAttnSmallBlock && s.Dh >= 32; }

// Small shapes run on one thread (SerialIfSmall, tensor/cpu.h).
void attention_fwd(const AttentionShape& s, const float* q, const float* k, const float* v, float* o, float* lse,
                   Precision prec) {
  const SerialIfSmall serial(s.flops_fwd());
  if (prec == Precision::bf16 && attention_bf16_preferred(s) && attention_fwd_bf16(s, q, k, v, o, lse)) return;
  if (!attention_fwd_simd(best_isa(), s, q, k, v, o, lse)) attention_fwd_ref<float>(s, q, k, v, o, lse);
}
void attention_bwd(const AttentionShape& s, const float* q, const float* k, const float* v, const float* o,
                   const float* lse, const float* go, float* gq, float* gk, float* gv, Precision prec) {
  const SerialIfSmall serial(2 * s.flops_fwd());
  if (prec == Precision::bf16 && attention_bf16_preferred(s) && attention_bwd_bf16(s, q, k, v, o, lse, go, gq, gk, gv))
    return;
  if (!attention_bwd_simd(best_isa(), s, q, k, v, o, lse, go, gq, gk, gv))
    attention_bwd_ref<float>(s, q, k, v, o, lse, go, gq, gk, gv);
}

}  // namespace genudc
