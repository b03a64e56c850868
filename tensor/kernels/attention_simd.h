// Fused attention SIMD drivers over the xsimd Arch (instantiated in attention_avx512.cpp /
// attention_avx2.cpp). Blocks of BLK queries x BLK keys (kAttnBlock, or kAttnSmallBlock where it pads
// fewer tokens): scores live only in a per-thread block buffer (never T x T). Forward: online
// softmax (running max m and sum l per query, l kept per vector lane; output rescaled when the max
// grows). Backward (FlashAttention-2 style): one task per key block recomputes P from the saved
// lse, owns dK and dV of its keys, and adds dQ into a per-thread copy; with enough batch x heads for
// the threads, one task per b (FlashAttention's batch-head parallelism) owns all three, no
// per-thread copies. The products are a policy: Fp32Products (every product the one small GEMM
// below) or Bf16Products (vdpbf16ps on bf16 pairs, attention_bf16_simd.h), with the softmax's
// exponentials and where it puts P and dS; the softmax is fp32 in both.
#pragma once
#include <omp.h>

#include <cmath>
#include <cstdint>
#include <type_traits>
#include <xsimd/xsimd.hpp>

#include "attention_plan.h"
#include "tensor/profiler.h"

namespace genudc::attention_detail {

// token block starting at token t0 of a blocked channel-major operand: (Dpad, BLK) items
template <class T>
const T* token_block(const AttnPlan& p, const T* x, int b, int64_t t0, int64_t items_per_column) {
  return x + (int64_t(b) * (p.Tpad / p.blk) + t0 / p.blk) * items_per_column * p.blk;
}

// Covers an (M, N) output with register tiles: strips of MR rows, each with as many 4-, then 2-, then
// 1-vector tiles (VB floats per vector) as fit. tile(NV, i, j) computes the tile at row i, column j
// (NV a std::integral_constant). Shared by the fp32 and bf16 products.
template <int MR, int VB, class Tile>
inline void register_tiles(int64_t M, int64_t N, Tile&& tile) {
  for (int64_t i = 0; i < M; i += MR) {
    int64_t j = 0;
    for (; j + 4 * VB <= N; j += 4 * VB) tile(std::integral_constant<int, 4>{}, i, j);
    for (; j + 2 * VB <= N; j += 2 * VB) tile(std::integral_constant<int, 2>{}, i, j);
    for (; j < N; j += VB) tile(std::integral_constant<int, 1>{}, i, j);
  }
}

// The fp32 products: small GEMMs on the fp32 copies of the plan, for blocks of BLK_ tokens (register
// tiles of 6 / 3 rows for 96-token blocks, 4 / 2 rows for 64-token ones, AVX-512 / AVX2).
template <class Arch, int BLK_ = kAttnBlock>
struct Fp32Products {
  using B = xsimd::batch<float, Arch>;
  static constexpr int VB = int(B::size), BLK = BLK_;
  static constexpr int MR = BLK % 6 == 0 ? (VB == 16 ? 6 : 3) : (VB == 16 ? 4 : 2);
  static_assert(BLK % MR == 0 && BLK % VB == 0, "blocks must hold whole register tiles");

  // C (M, N) (+)= A (M, K) @ Bm (K, N): A[i][k] = a[i * ars + k * acs] (any strides), Bm and C row-major
  // (ldb, ldc). M % MR == 0, N % VB == 0. Register tile MR x NV vectors.
  template <int NV>
  static void mm_tile(int64_t K, const float* a, int64_t ars, int64_t acs, const float* bm, int64_t ldb, float* c,
                      int64_t ldc, bool accumulate) {
    B acc[MR][NV];
    for (int r = 0; r < MR; ++r)
      for (int v = 0; v < NV; ++v) acc[r][v] = accumulate ? B::load_unaligned(c + r * ldc + v * VB) : B(0.f);
    for (int64_t k = 0; k < K; ++k) {
      B b_vec[NV];
      for (int v = 0; v < NV; ++v) b_vec[v] = B::load_unaligned(bm + k * ldb + v * VB);
      for (int r = 0; r < MR; ++r) {
        const B a_bcast(a[r * ars + k * acs]);
        for (int v = 0; v < NV; ++v) acc[r][v] = xsimd::fma(a_bcast, b_vec[v], acc[r][v]);
      }
    }
    for (int r = 0; r < MR; ++r)
      for (int v = 0; v < NV; ++v) acc[r][v].store_unaligned(c + r * ldc + v * VB);
  }
  static void mm(int64_t M, int64_t N, int64_t K, const float* a, int64_t ars, int64_t acs, const float* bm,
                 int64_t ldb, float* c, int64_t ldc, bool accumulate) {
    register_tiles<MR, VB>(M, N, [&](auto nv, int64_t i, int64_t j) {
      mm_tile<decltype(nv)::value>(K, a + i * ars, ars, acs, bm + j, ldb, c + i * ldc + j, ldc, accumulate);
    });
  }

  static const float* block(const AttnPlan& p, const float* x, int b, int64_t t0) {
    return token_block(p, x, b, t0, p.Dpad);
  }
  // exp(scale * s - m), the softmax's exponentials
  static B exp_scaled(const B& s, float scale, float m) { return xsimd::exp(xsimd::fms(B(scale), s, B(m))); }
  // The softmax's results where the products below read them: P (BLK, BLK) in s (items e.. e + 2 VB,
  // e = row * BLK + key), and in the backward P and scale * dS of query rows r, r + 1 at keys j.. in
  // pm, ds.
  static void put_p(float* s, void*, int64_t e, const B* pv) {
    pv[0].store_aligned(s + e);
    pv[1].store_aligned(s + e + VB);
  }
  static void put_grad_operands(float* pm, float* ds, void*, int r, int j, const B* pv, const B* dsv) {
    for (int h = 0; h < 2; ++h) {
      pv[h].store_aligned(pm + (r + h) * BLK + j);
      dsv[h].store_aligned(ds + (r + h) * BLK + j);
    }
  }
  // s (BLK, BLK) = scores of query block i0 against key block j0 (unscaled): Q^T K over channels.
  static void scores(const AttnPlan& p, int b, int64_t i0, int64_t j0, float* s, void*) {
    mm(BLK, BLK, p.Dpad, block(p, p.q, b, i0), 1, BLK, block(p, p.k, b, j0), BLK, s, BLK, false);
  }
  // dp (BLK, BLK) = GO^T V over channels
  static void dp(const AttnPlan& p, int b, int64_t i0, int64_t j0, float* dp, void*) {
    mm(BLK, BLK, p.Dpad, block(p, p.go, b, i0), 1, BLK, block(p, p.v, b, j0), BLK, dp, BLK, false);
  }
  // o (BLK, D) += P (BLK, BLK keys) @ Vt (keys j0.., D)
  static void pv(const AttnPlan& p, int b, int64_t j0, const float* pm, float* o, void*) {
    mm(BLK, p.Dpad, BLK, pm, BLK, 1, p.vt + (b * p.Tpad + j0) * p.Dpad, p.Dpad, o, p.Dpad, true);
  }
  // dVt (keys, D) += P^T @ GOt;  dKt += dS^T @ Qt;  dQt (queries, D) += dS @ Kt; = where kv_first,
  // q_first (their first terms: the buffers start unwritten)
  static void grads(const AttnPlan& p, int b, int64_t i0, int64_t j0, const float* pm, const float* ds, float* dqt,
                    void*, bool kv_first, bool q_first) {
    const int64_t D = p.Dpad, row0 = (b * p.Tpad + i0) * D, key0 = (b * p.Tpad + j0) * D;
    mm(BLK, D, BLK, pm, 1, BLK, p.got + row0, D, p.dvt + key0, D, !kv_first);
    mm(BLK, D, BLK, ds, 1, BLK, p.qt + row0, D, p.dkt + key0, D, !kv_first);
    mm(BLK, D, BLK, ds, BLK, 1, p.kt + key0, D, dqt + row0, D, !q_first);
  }
};

// The fused driver over the products P (Fp32Products<Arch> or Bf16Products, attention_bf16_simd.h).
template <class Arch, class P = Fp32Products<Arch>>
struct AttentionSimd {
  using B = xsimd::batch<float, Arch>;
  static constexpr int VB = int(B::size), BLK = P::BLK;  // p.blk must be BLK (the dispatch sees to it)

  static B lanes() {  // 0, 1, .., VB - 1
    alignas(64) float t[VB];
    for (int i = 0; i < VB; ++i) t[i] = float(i);
    return B::load_aligned(t);
  }
  static float hmax(const B& v) {
    if constexpr (VB == 16) {
      return _mm512_reduce_max_ps(v);  // a shuffle tree (max is exact: the order does not matter)
    } else {
      alignas(64) float t[VB];
      v.store_aligned(t);
      float m = t[0];
      for (int i = 1; i < VB; ++i) m = t[i] > m ? t[i] : m;
      return m;
    }
  }

  static void fwd(const AttnPlan& p) {
    const int64_t blocks = p.Tpad / BLK, D = p.Dpad;
    const profiler::Region region("attention.fwd");  // a span per thread (profiler.h)
#pragma omp parallel for schedule(dynamic) firstprivate(region)  // query blocks are independent
    for (int64_t t = 0; t < p.B * blocks; ++t) {
      const int b = int(t / blocks);
      const int64_t i0 = (t % blocks) * BLK;
      float* s = p.scratch + omp_get_thread_num() * p.scratch_floats;  // (BLK, BLK) scores, then P
      float* o = s + 2 * BLK * BLK;                                  // (BLK, D) unnormalised output
      float* lv = s + BLK * BLK;                                     // (BLK, VB) running sums, per lane
      float* m = o + 2 * BLK * D;                                    // (BLK) running max (scaled)
      void* ws = p.pair_scratch ? p.pair_scratch + omp_get_thread_num() * p.pair_scratch_items : nullptr;
      for (int64_t e = 0; e < BLK * D; ++e) o[e] = 0.f;
      for (int r = 0; r < BLK; ++r) {
        m[r] = -INFINITY;
        B(0.f).store_aligned(lv + r * VB);
      }
      for (int64_t j0 = 0; j0 < p.Tpad; j0 += BLK) {
        P::scores(p, b, i0, j0, s, ws);
        const int valid = int(p.T - j0 < BLK ? p.T - j0 : BLK);  // keys past T are padding
        for (int r = 0; r < BLK; ++r) {
          float* sr = s + r * BLK;
          for (int j = valid; j < BLK; ++j) sr[j] = -INFINITY;
          B mx_v(-INFINITY);
          for (int j = 0; j < BLK; j += VB) mx_v = xsimd::max(mx_v, B::load_aligned(sr + j));
          // the max grows only if a lane passes it (then reduced; scale * max = max of scale *)
          const bool grows = xsimd::any(B(p.scale) * mx_v > B(m[r]));
          const float mx = grows ? std::fmax(m[r], p.scale * hmax(mx_v)) : m[r];
          const float alpha = mx == m[r] ? 1.f : std::exp(m[r] - mx);  // 0 on the first block (m = -inf)
          B sum_v(0.f);
          for (int j = 0; j < BLK; j += 2 * VB) {  // BLK % (2 VB) == 0
            const B e[2] = {P::exp_scaled(B::load_aligned(sr + j), p.scale, mx),
                            P::exp_scaled(B::load_aligned(sr + j + VB), p.scale, mx)};
            P::put_p(s, ws, r * BLK + j, e);
            sum_v += e[0];
            sum_v += e[1];
          }
          xsimd::fma(B::load_aligned(lv + r * VB), B(alpha), sum_v).store_aligned(lv + r * VB);
          m[r] = mx;
          if (alpha != 1.f)
            for (int64_t d = 0; d < D; d += VB) (B::load_aligned(o + r * D + d) * B(alpha)).store_aligned(o + r * D + d);
        }
        P::pv(p, b, j0, s, o, ws);
      }
      for (int r = 0; r < BLK; ++r) {
        const float l = xsimd::hadd(B::load_aligned(lv + r * VB));
        const B inv(1.f / l);
        for (int64_t d = 0; d < D; d += VB)
          (B::load_aligned(o + r * D + d) * inv).store_unaligned(p.ot + (b * p.Tpad + i0 + r) * D + d);
        p.lse_out[b * p.Tpad + i0 + r] = m[r] + std::log(l);
      }
    }
  }

  // Key block j0 of b against every query block: adds its dK, dV (owned) and dQ into dqt.
  static void bwd_key_block(const AttnPlan& p, int b, int64_t j0, float* pm, float* ds, float* dqt, void* ws) {
    const int valid = int(p.T - j0 < BLK ? p.T - j0 : BLK);
    for (int64_t i0 = 0; i0 < p.Tpad; i0 += BLK) {
      P::scores(p, b, i0, j0, pm, ws);
      P::dp(p, b, i0, j0, ds, ws);
      for (int r = 0; r < BLK; r += 2) {  // two query rows at a time (the bf16 pairs across queries)
        const float* lse = p.lse + b * p.Tpad + i0 + r;
        const float* delta = p.delta + b * p.Tpad + i0 + r;
        for (int j = 0; j < BLK; j += VB) {
          B pv[2], dsv[2];
          for (int h = 0; h < 2; ++h) {
            const int64_t e = (r + h) * BLK + j;
            pv[h] = P::exp_scaled(B::load_aligned(pm + e), p.scale, lse[h]);
            dsv[h] = B(p.scale) * pv[h] * (B::load_aligned(ds + e) - B(delta[h]));
            if (j + VB > valid) {  // padded keys: P = dS = 0
              const auto live = lanes() < B(float(valid - j));
              pv[h] = xsimd::select(live, pv[h], B(0.f)), dsv[h] = xsimd::select(live, dsv[h], B(0.f));
            }
          }
          P::put_grad_operands(pm, ds, ws, r, j, pv, dsv);
        }
      }
      P::grads(p, b, i0, j0, pm, ds, dqt, ws, i0 == 0, p.bwd_per_batch && j0 == 0);
    }
  }

  // One task per (b, key block), dQ into per-thread copies; or, with p.bwd_per_batch, one task per b
  // (its key blocks in order), dQ straight into the one copy dqt_priv: no copies to zero and sum.
  static void bwd(const AttnPlan& p) {
    const int64_t blocks = p.Tpad / BLK, D = p.Dpad;
    const int64_t tasks = p.bwd_per_batch ? p.B : p.B * blocks;
    const profiler::Region region("attention.bwd");  // a span per thread (profiler.h)
#pragma omp parallel for schedule(static) firstprivate(region)
    for (int64_t t = 0; t < tasks; ++t) {
      const int th = omp_get_thread_num();
      float* pm = p.scratch + th * p.scratch_floats;  // (BLK, BLK): S, then P
      float* ds = pm + BLK * BLK;                      // (BLK, BLK): dP, then scale * dS
      void* ws = p.pair_scratch ? p.pair_scratch + th * p.pair_scratch_items : nullptr;
      if (p.bwd_per_batch) {
        for (int64_t j0 = 0; j0 < p.Tpad; j0 += BLK) bwd_key_block(p, int(t), j0, pm, ds, p.dqt_priv, ws);
      } else {
        float* dqt = p.dqt_priv + int64_t(th) * p.B * p.Tpad * D;
        bwd_key_block(p, int(t / blocks), (t % blocks) * BLK, pm, ds, dqt, ws);
      }
    }
  }
};

}  // namespace genudc::attention_detail
