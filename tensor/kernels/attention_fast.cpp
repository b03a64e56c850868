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
#include "tensor/tensor.h"

namespace genudc {

using attention_detail::AttnPlan;
using attention_detail::kAttnBlock;

namespace {

struct Padded {
  int B, Dh, T, Dpad, Tpad;
  int64_t floats() const { return int64_t(B) * Dpad * Tpad; }
};

// A zero-filled workspace from the caching allocator (memset: Tensor::zeros fills element by element).
Tensor zeroed(int64_t floats) {
  Tensor t = Tensor::empty(Shape{floats});
  std::memset(t.data(), 0, sizeof(float) * floats);
  return t;
}

Padded padded_dims(const AttentionShape& s, bool avx512) {
  const int VB = avx512 ? 16 : 8;
  return {s.B, s.Dh, s.T, (s.Dh + VB - 1) / VB * VB, (s.T + kAttnBlock - 1) / kAttnBlock * kAttnBlock};
}

// src (B, Dh, T) -> channel-major in token blocks (B, Tpad / kAttnBlock, Dpad, kAttnBlock), zeros in the
// padding. (A plain (Dpad, Tpad) plane would put the channel rows of a block 4 * Tpad bytes apart:
// with Tpad = 4096 they all fall in the same L1 sets.)
Tensor channel_major(const Padded& d, const float* src) {
  Tensor t = zeroed(d.floats());
  float* dst = t.data();
  const int blocks = d.Tpad / kAttnBlock;
#pragma omp parallel for collapse(2) schedule(static)
  for (int b = 0; b < d.B; ++b)
    for (int c = 0; c < d.Dh; ++c)
      for (int i = 0; i < d.T; ++i)
        dst[((int64_t(b) * blocks + i / kAttnBlock) * d.Dpad + c) * kAttnBlock + i % kAttnBlock] =
            src[(int64_t(b) * d.Dh + c) * d.T + i];
  return t;
}

// src (B, Dh, T) -> token-major (B, Tpad, Dpad), zeros in the padding
Tensor token_major(const Padded& d, const float* src) {
  Tensor t = zeroed(d.floats());
  float* dst = t.data();
#pragma omp parallel for collapse(2) schedule(static)
  for (int b = 0; b < d.B; ++b)
    for (int i = 0; i < d.T; ++i)
      for (int c = 0; c < d.Dh; ++c) dst[(int64_t(b) * d.Tpad + i) * d.Dpad + c] = src[(int64_t(b) * d.Dh + c) * d.T + i];
  return t;
}

// dst (B, Dh, T) (+)= token-major src (B, Tpad, Dpad)
void add_from_token_major(const Padded& d, const float* src, float* dst, bool accumulate) {
#pragma omp parallel for collapse(2) schedule(static)
  for (int b = 0; b < d.B; ++b)
    for (int c = 0; c < d.Dh; ++c)
      for (int i = 0; i < d.T; ++i) {
        float& out = dst[(int64_t(b) * d.Dh + c) * d.T + i];
        const float v = src[(int64_t(b) * d.Tpad + i) * d.Dpad + c];
        out = accumulate ? out + v : v;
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
  p.scratch_floats = attention_detail::attention_scratch_floats(d.Dpad);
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
  Tensor scratch, pair_scratch, qc = channel_major(d, q), kc = channel_major(d, k), vt = token_major(d, v);
  Tensor ot = Tensor::empty(Shape{d.floats()}), lse_p = Tensor::empty(Shape{int64_t(d.B) * d.Tpad});
  AttnPlan p = base_plan(s, d, bf16, scratch, pair_scratch);
  p.q = qc.data(), p.k = kc.data(), p.vt = vt.data(), p.ot = ot.data(), p.lse_out = lse_p.data();
  std::vector<Tensor> keep;
  if (bf16) {
    p.qp = row_pairs(qc, kAttnBlock, keep), p.kp = row_pairs(kc, kAttnBlock, keep), p.vtp = row_pairs(vt, d.Dpad, keep);
    attention_detail::attention_fwd_avx512bf16(p);
  } else if (avx512) {
    attention_detail::attention_fwd_avx512(p);
  } else {
    attention_detail::attention_fwd_avx2(p);
  }
  add_from_token_major(d, ot.data(), o, false);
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
  Tensor scratch, pair_scratch, qc = channel_major(d, q), kc = channel_major(d, k), vc = channel_major(d, v);
  Tensor goc = channel_major(d, go), qt = token_major(d, q), kt = token_major(d, k), got = token_major(d, go);
  Tensor lse_p = Tensor::empty(Shape{int64_t(d.B) * d.Tpad}), delta = zeroed(int64_t(d.B) * d.Tpad);
  // lse padded with +inf (P = 0 on padded queries); delta[b, i] = sum_c go[b, c, i] * o[b, c, i]
  float* lp = lse_p.data();
  float* dl = delta.data();
#pragma omp parallel for schedule(static)
  for (int b = 0; b < d.B; ++b)
    for (int i = 0; i < d.Tpad; ++i) {
      lp[int64_t(b) * d.Tpad + i] = i < d.T ? lse[int64_t(b) * d.T + i] : INFINITY;
      if (i >= d.T) continue;
      float acc = 0.f;
      for (int c = 0; c < d.Dh; ++c) {
        const int64_t e = (int64_t(b) * d.Dh + c) * d.T + i;
        acc += go[e] * o[e];
      }
      dl[int64_t(b) * d.Tpad + i] = acc;
    }
  Tensor dkt = zeroed(d.floats()), dvt = zeroed(d.floats());
  Tensor dq_priv = zeroed(d.floats() * threads);
  AttnPlan p = base_plan(s, d, bf16, scratch, pair_scratch);
  p.q = qc.data(), p.k = kc.data(), p.v = vc.data(), p.go = goc.data();
  p.qt = qt.data(), p.kt = kt.data(), p.got = got.data(), p.lse = lp, p.delta = dl;
  p.dkt = dkt.data(), p.dvt = dvt.data(), p.dqt_priv = dq_priv.data();
  std::vector<Tensor> keep;
  if (bf16) {
    p.qp = row_pairs(qc, kAttnBlock, keep), p.kp = row_pairs(kc, kAttnBlock, keep);
    p.vp = row_pairs(vc, kAttnBlock, keep), p.gop = row_pairs(goc, kAttnBlock, keep);
    p.qtp = row_pairs(qt, d.Dpad, keep), p.ktp = row_pairs(kt, d.Dpad, keep), p.gotp = row_pairs(got, d.Dpad, keep);
    attention_detail::attention_bwd_avx512bf16(p);
  } else if (avx512) {
    attention_detail::attention_bwd_avx512(p);
  } else {
    attention_detail::attention_bwd_avx2(p);
  }
  for (int th = 0; th < threads; ++th) add_from_token_major(d, dq_priv.data() + th * d.floats(), gq, true);
  add_from_token_major(d, dkt.data(), gk, true);
  add_from_token_major(d, dvt.data(), gv, true);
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

// Small shapes run on one thread (SerialIfSmall, tensor/cpu.h).
void attention_fwd(const AttentionShape& s, const float* q, const float* k, const float* v, float* o, float* lse,
                   Precision prec) {
  const SerialIfSmall serial(s.flops_fwd());
  if (prec == Precision::bf16 && attention_fwd_bf16(s, q, k, v, o, lse)) return;
  if (!attention_fwd_simd(best_isa(), s, q, k, v, o, lse)) attention_fwd_ref<float>(s, q, k, v, o, lse);
}
void attention_bwd(const AttentionShape& s, const float* q, const float* k, const float* v, const float* o,
                   const float* lse, const float* go, float* gq, float* gk, float* gv, Precision prec) {
  const SerialIfSmall serial(2 * s.flops_fwd());
  if (prec == Precision::bf16 && attention_bwd_bf16(s, q, k, v, o, lse, go, gq, gk, gv)) return;
  if (!attention_bwd_simd(best_isa(), s, q, k, v, o, lse, go, gq, gk, gv))
    attention_bwd_ref<float>(s, q, k, v, o, lse, go, gq, gk, gv);
}

}  // namespace genudc
