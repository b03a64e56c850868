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

// Tokens per block (attention_plan.h): the one that pads fewer tokens, ties to 96 (1 thread, CPU time,
// attention_512tok_c32_b64 at 64 / 96: 512 tokens unpadded instead of 576, fwd | fwd+bwd bf16 16.5 /
// 18.4 | 48.2 / 54.8 ms, fp32 19.4 / 22.8 | 59.0 / 66.3; attention_4096tok_c64 ties: bf16 18.3 / 18.3 |
// 53.7 / 54.4, fp32 29.3 / 29.5 | 87.9 / 84.9).
Padded padded_dims(const AttentionShape& s, bool avx512) {
  using attention_detail::kAttnSmallBlock;
  const int VB = avx512 ? 16 : 8;
  const int blk = round_up(s.T, kAttnSmallBlock) < round_up(s.T, kAttnBlock) ? kAttnSmallBlock : kAttnBlock;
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

// dst (B, Dh, T) (+)= the sum of the token-major copies src[0..n) (B, Tpad, Dpad), added in order.
// Eight tokens at a time: 8 x 8 register transposes where the channels and tokens come in whole tiles,
// else scalar (the same additions in the same order either way).
void add_from_token_major(const Padded& d, const float* const* src, int n, float* dst, bool accumulate) {
  const bool tiles = d.Dh % 8 == 0 && d.T % 8 == 0;
#pragma omp for collapse(2) schedule(static) nowait
  for (int b = 0; b < d.B; ++b)
    for (int i0 = 0; i0 < d.T; i0 += 8) {
      float* out = dst + int64_t(b) * d.Dh * d.T + i0;  // (Dh, T)
      const int64_t e0 = (int64_t(b) * d.Tpad + i0) * d.Dpad;
      if (tiles) {
        for (int c0 = 0; c0 < d.Dh; c0 += 8) {
          __m256 acc[8];
          for (int s = 0; s < n; ++s) {
            __m256 r[8];
            for (int j = 0; j < 8; ++j) r[j] = _mm256_loadu_ps(src[s] + e0 + int64_t(j) * d.Dpad + c0);
            transpose8x8(r);  // r[k]: channel c0 + k, tokens i0 .. i0 + 7
            for (int k = 0; k < 8; ++k) {
              const __m256 base = s > 0 ? acc[k] : accumulate ? _mm256_loadu_ps(out + int64_t(c0 + k) * d.T) : r[k];
              acc[k] = s > 0 || accumulate ? _mm256_add_ps(base, r[k]) : base;
            }
          }
          for (int k = 0; k < 8; ++k) _mm256_storeu_ps(out + int64_t(c0 + k) * d.T, acc[k]);
        }
        continue;
      }
      for (int c = 0; c < d.Dh; ++c)
        for (int j = 0; j < 8 && i0 + j < d.T; ++j) {
          float& o = out[int64_t(c) * d.T + j];
          const int64_t e = e0 + int64_t(j) * d.Dpad + c;
          float v = accumulate ? o + src[0][e] : src[0][e];
          for (int s = 1; s < n; ++s) v += src[s][e];
          o = v;
        }
    }
}

// The bf16 kernels' operands straight from src (B, Dh, T), without the fp32 copies (bf16.h's bits, zeros
// in the padding), orphaned `omp for nowait` loops as above. Channel pairs (B, Tpad / blk, Dpad / 2,
// blk): dst[b][t / blk][c2][t % blk] = bf16_pair(src[b][2 c2][t], src[b][2 c2 + 1][t]).
void channel_pairs_into(const Padded& d, const float* src, uint32_t* dst) {
  const int blocks = d.Tpad / d.blk;
#pragma omp for collapse(2) schedule(static) nowait
  for (int b = 0; b < d.B; ++b)
    for (int c2 = 0; c2 < d.Dpad / 2; ++c2)
      for (int blk = 0; blk < blocks; ++blk) {
        uint32_t* out = dst + ((int64_t(b) * blocks + blk) * (d.Dpad / 2) + c2) * d.blk;
        const int n = 2 * c2 < d.Dh ? std::max(0, std::min(d.blk, d.T - blk * d.blk)) : 0;
        const float* lo = src + (int64_t(b) * d.Dh + 2 * c2) * d.T + int64_t(blk) * d.blk;
        if (n > 0) bf16_pairs(lo, 2 * c2 + 1 < d.Dh ? lo + d.T : nullptr, n, out);
        for (int i = n; i < d.blk; ++i) out[i] = 0;
      }
}

// Token pairs (B, Tpad / 2, Dpad): dst[b][t2][c] = bf16_pair(src[b][c][2 t2], src[b][c][2 t2 + 1]).
// 16 tokens x 8 channels at a time (bf16_pairs_8x8_transposed) where they come in whole tiles.
void token_pairs_into(const Padded& d, const float* src, uint32_t* dst) {
  const bool tiles = d.Dh % 8 == 0 && d.T % 16 == 0;
#pragma omp for collapse(2) schedule(static) nowait
  for (int b = 0; b < d.B; ++b)
    for (int i0 = 0; i0 < d.Tpad; i0 += 16) {  // Tpad is a multiple of 16
      uint32_t* out = dst + (int64_t(b) * d.Tpad + i0) / 2 * d.Dpad;  // (8 pairs, Dpad)
      const float* in = src + int64_t(b) * d.Dh * d.T;                 // (Dh, T)
      int c_done = 0;
      if (tiles && i0 < d.T) {
        for (int c0 = 0; c0 < d.Dh; c0 += 8)
          bf16_pairs_8x8_transposed(in + int64_t(c0) * d.T + i0, d.T, out + c0, d.Dpad);
        c_done = d.Dh;
      }
      for (int kk = 0; kk < 8; ++kk) {
        const int i = i0 + 2 * kk, n = i < d.T ? d.Dh : 0;
        for (int c = c_done; c < n; ++c) {
          const float* x = in + int64_t(c) * d.T + i;
          out[int64_t(kk) * d.Dpad + c] = bf16_pair(x[0], i + 1 < d.T ? x[1] : 0.f);
        }
        for (int c = std::max(n, c_done); c < d.Dpad; ++c) out[int64_t(kk) * d.Dpad + c] = 0;
      }
    }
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
  const Padded d = padded_dims(s, avx512);
  // fp32: channel-major q, k, token-major v; bf16: their pairs (half the floats)
  auto buffer = [&](int64_t floats) { return Tensor::empty(Shape{floats}); };
  auto pairs = [](Tensor& t) { return reinterpret_cast<uint32_t*>(t.data()); };
  const int64_t copy_floats = bf16 ? d.floats() / 2 : d.floats();
  Tensor scratch, pair_scratch, qc = buffer(copy_floats), kc = buffer(copy_floats), vt = buffer(copy_floats);
  const profiler::Region span("attention.fwd.copies");  // a span per thread
#pragma omp parallel firstprivate(span)
  if (bf16) {
    channel_pairs_into(d, q, pairs(qc));
    channel_pairs_into(d, k, pairs(kc));
    token_pairs_into(d, v, pairs(vt));
  } else {
    channel_major_into(d, q, qc.data());
    channel_major_into(d, k, kc.data());
    token_major_into(d, v, vt.data());
  }
  Tensor ot = buffer(d.floats()), lse_p = buffer(int64_t(d.B) * d.Tpad);
  AttnPlan p = base_plan(s, d, bf16, scratch, pair_scratch);
  p.ot = ot.data(), p.lse_out = lse_p.data();
  if (bf16) {
    p.qp = pairs(qc), p.kp = pairs(kc), p.vtp = pairs(vt);
    attention_detail::attention_fwd_avx512bf16(p);
  } else {
    p.q = qc.data(), p.k = kc.data(), p.vt = vt.data();
    if (avx512)
      attention_detail::attention_fwd_avx512(p);
    else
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
  const Padded d = padded_dims(s, avx512);
  const int threads = omp_get_max_threads();
  // one task per b when that balances the threads: no per-thread dQ copies (attention_simd.h)
  const bool per_batch = d.B % threads == 0 || d.B >= 4 * threads;
  const int dq_copies = per_batch ? 1 : threads;
  auto buffer = [&](int64_t floats) { return Tensor::empty(Shape{floats}); };
  auto pairs = [](Tensor& t) { return reinterpret_cast<uint32_t*>(t.data()); };
  // fp32: q, k, v, go channel-major, q, k, go token-major; bf16: their pairs (half the floats)
  const int64_t copy_floats = bf16 ? d.floats() / 2 : d.floats();
  Tensor scratch, pair_scratch, qc = buffer(copy_floats), kc = buffer(copy_floats), vc = buffer(copy_floats);
  Tensor goc = buffer(copy_floats), qt = buffer(copy_floats), kt = buffer(copy_floats), got = buffer(copy_floats);
  Tensor lse_p = buffer(int64_t(d.B) * d.Tpad), delta = buffer(int64_t(d.B) * d.Tpad);
  Tensor dkt = buffer(d.floats()), dvt = buffer(d.floats()), dq_priv = buffer(d.floats() * dq_copies);
  float* lp = lse_p.data();
  float* dl = delta.data();
  const profiler::Region span("attention.bwd.copies");  // a span per thread
#pragma omp parallel firstprivate(span)
  {
    if (bf16) {
      channel_pairs_into(d, q, pairs(qc));
      channel_pairs_into(d, k, pairs(kc));
      channel_pairs_into(d, v, pairs(vc));
      channel_pairs_into(d, go, pairs(goc));
      token_pairs_into(d, q, pairs(qt));
      token_pairs_into(d, k, pairs(kt));
      token_pairs_into(d, go, pairs(got));
    } else {
      channel_major_into(d, q, qc.data());
      channel_major_into(d, k, kc.data());
      channel_major_into(d, v, vc.data());
      channel_major_into(d, go, goc.data());
      token_major_into(d, q, qt.data());
      token_major_into(d, k, kt.data());
      token_major_into(d, go, got.data());
    }
    // lse padded with +inf (P = 0 on padded queries); delta[b, i] = sum_c go[b, c, i] * o[b, c, i]
#pragma omp for schedule(static) nowait
    for (int b = 0; b < d.B; ++b) {
      float* lb = lp + int64_t(b) * d.Tpad;
      float* db = dl + int64_t(b) * d.Tpad;
      for (int i = 0; i < d.Tpad; ++i) lb[i] = i < d.T ? lse[int64_t(b) * d.T + i] : INFINITY, db[i] = 0.f;
      for (int c = 0; c < d.Dh; ++c) {  // channels in order for each token, tokens side by side
        const float *gr = go + (int64_t(b) * d.Dh + c) * d.T, *orow = o + (int64_t(b) * d.Dh + c) * d.T;
        for (int i = 0; i < d.T; ++i) db[i] += gr[i] * orow[i];
      }
    }
    if (!per_batch) {  // the per-thread dQ copies start at zero (attention_plan.h)
      float* x = dq_priv.data();
      const int64_t n = dq_priv.numel();
#pragma omp for schedule(static) nowait
      for (int64_t e = 0; e < n; ++e) x[e] = 0.f;
    }
  }
  AttnPlan p = base_plan(s, d, bf16, scratch, pair_scratch);
  p.lse = lp, p.delta = dl;
  p.dkt = dkt.data(), p.dvt = dvt.data(), p.dqt_priv = dq_priv.data(), p.bwd_per_batch = per_batch;
  if (bf16) {
    p.qp = pairs(qc), p.kp = pairs(kc), p.vp = pairs(vc), p.gop = pairs(goc);
    p.qtp = pairs(qt), p.ktp = pairs(kt), p.gotp = pairs(got);
    attention_detail::attention_bwd_avx512bf16(p);
  } else {
    p.q = qc.data(), p.k = kc.data(), p.v = vc.data(), p.go = goc.data();
    p.qt = qt.data(), p.kt = kt.data(), p.got = got.data();
    if (avx512)
      attention_detail::attention_bwd_avx512(p);
    else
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
