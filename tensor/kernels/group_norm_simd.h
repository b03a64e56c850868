// GroupNorm (+ fused SiLU) SIMD drivers over the xsimd Arch (instantiated in group_norm_avx512.cpp /
// group_norm_avx2.cpp). One task per (n, group): the group's CG * S contiguous floats stay in L2
// between its passes. fwd's and apply's tasks go owner-first (share_queue.h): thread t takes its
// contiguous thread_share of the (n, group)s first, at N > 1 the batch items whose x the conv before
// wrote on that thread and whose y the conv after packs on it (their blocks and packs split the
// (item, plane) space the same way); another thread reads them at about half the bandwidth in the
// VM's far state (docs/kernels.md "Session 16: group norm in the training steps"). Channel sums for
// ggamma / gbeta go to part (N, C, 2) and are added up over n in a fixed order by the caller, so the
// result does not depend on the thread count.
#pragma once
#include <omp.h>

#include <cmath>
#include <cstdint>
#include <xsimd/xsimd.hpp>

#include "group_norm.h"
#include "share_queue.h"
#include "thread_scratch.h"
#include "tensor/profiler.h"

namespace genudc::group_norm_detail {

template <class Arch>
struct GroupNormSimd {
  using B = xsimd::batch<float, Arch>;
  static constexpr int VB = int(B::size);

  static B silu(const B& z) { return z / (B(1.f) + xsimd::exp(-z)); }
  // d silu(z) / dz = sig(z) * (1 + z * (1 - sig(z)))
  static B silu_grad(const B& z) {
    const B sg = B(1.f) / (B(1.f) + xsimd::exp(-z));
    return sg * (B(1.f) + z * (B(1.f) - sg));
  }

  // sum of x[0..n) and sum of (x - mu)^2, 4 vector accumulators each, in double at the end
  static double sum(const float* x, int64_t n) {
    B a0(0.f), a1(0.f), a2(0.f), a3(0.f);
    int64_t i = 0;
    for (; i + 4 * VB <= n; i += 4 * VB) {
      a0 += B::load_unaligned(x + i), a1 += B::load_unaligned(x + i + VB);
      a2 += B::load_unaligned(x + i + 2 * VB), a3 += B::load_unaligned(x + i + 3 * VB);
    }
    double s = double(xsimd::hadd(a0 + a1)) + double(xsimd::hadd(a2 + a3));
    for (; i < n; ++i) s += x[i];
    return s;
  }
  static double sum_sq_dev(const float* x, int64_t n, float mu) {
    B a0(0.f), a1(0.f);
    const B m(mu);
    int64_t i = 0;
    for (; i + 2 * VB <= n; i += 2 * VB) {
      const B d0 = B::load_unaligned(x + i) - m, d1 = B::load_unaligned(x + i + VB) - m;
      a0 = xsimd::fma(d0, d0, a0), a1 = xsimd::fma(d1, d1, a1);
    }
    double s = double(xsimd::hadd(a0 + a1));
    for (; i < n; ++i) s += double(x[i] - mu) * double(x[i] - mu);
    return s;
  }

  // y of group t = (n, g) (CG * S floats at t * CG * S) from its mean mu and rstd rs
  static void apply_group(const GroupNormShape& s, int64_t t, const float* x, const float* gamma, const float* beta,
                          float mu, float rs, float* y) {
    const int CG = s.C / s.G, g = int(t % s.G);
    const int64_t S = s.S, base = t * CG * S;  // (n, g) groups are contiguous and in task order
    for (int cg = 0; cg < CG; ++cg) {
      const int c = g * CG + cg;
      const float a = rs * (gamma ? gamma[c] : 1.f), b = (beta ? beta[c] : 0.f) - mu * a;
      const float* xc = x + base + cg * S;
      float* yc = y + base + cg * S;
      int64_t i = 0;
      for (; i + VB <= S; i += VB) {
        const B z = xsimd::fma(B::load_unaligned(xc + i), B(a), B(b));
        (s.silu ? silu(z) : z).store_unaligned(yc + i);
      }
      for (; i < S; ++i) {
        const float z = xc[i] * a + b;
        yc[i] = s.silu ? z / (1.f + std::exp(-z)) : z;
      }
    }
  }

  static void fwd(const GroupNormShape& s, const float* x, const float* gamma, const float* beta, float* y,
                  float* mean, float* rstd) {
    const int64_t GS = int64_t(s.C / s.G) * s.S;
    const profiler::Region region("group_norm.fwd");  // a span per thread (profiler.h)
    conv3d_detail::ShareQueue queue(int64_t(s.N) * s.G, omp_get_max_threads());
#pragma omp parallel firstprivate(region)
    queue.run([&](int64_t t) {
      const float* xg = x + t * GS;
      const float mu = float(sum(xg, GS) / double(GS));
      const float rs = float(1.0 / std::sqrt(sum_sq_dev(xg, GS, mu) / double(GS) + double(s.eps)));
      mean[t] = mu, rstd[t] = rs;
      apply_group(s, t, x, gamma, beta, mu, rs, y);
    });
  }

  // fwd's y from fwd's mean and rstd (the same bits), without the statistics passes
  static void apply(const GroupNormShape& s, const float* x, const float* gamma, const float* beta,
                    const float* mean, const float* rstd, float* y) {
    const profiler::Region region("group_norm.apply");  // a span per thread (profiler.h)
    conv3d_detail::ShareQueue queue(int64_t(s.N) * s.G, omp_get_max_threads());
#pragma omp parallel firstprivate(region)
    queue.run([&](int64_t t) { apply_group(s, t, x, gamma, beta, mean[t], rstd[t], y); });
  }

  // gz = dL/dz at (channel c, positions [i, i + VB)), z = x * a + b the affine output
  static B gz_at(const GroupNormShape& s, const float* xc, const float* gyc, int64_t i, float a, float b) {
    const B gyv = B::load_unaligned(gyc + i);
    if (!s.silu) return gyv;
    return gyv * silu_grad(xsimd::fma(B::load_unaligned(xc + i), B(a), B(b)));
  }
  // gz_at's gz, and fwd's y at the same positions (apply_group's bits) into yc: the SiLU's exp shared
  static B gz_y_at(const GroupNormShape& s, const float* xc, const float* gyc, int64_t i, float a, float b,
                   float* yc) {
    const B gyv = B::load_unaligned(gyc + i);
    const B z = xsimd::fma(B::load_unaligned(xc + i), B(a), B(b));
    if (!s.silu) {
      z.store_unaligned(yc + i);
      return gyv;
    }
    const B d = B(1.f) + xsimd::exp(-z);
    (z / d).store_unaligned(yc + i);
    const B sg = B(1.f) / d;
    return gyv * (sg * (B(1.f) + z * (B(1.f) - sg)));
  }
  static float gz_scalar(const GroupNormShape& s, float x, float gy, float a, float b) {
    if (!s.silu) return gy;
    const float z = x * a + b, sg = 1.f / (1.f + std::exp(-z));
    return gy * sg * (1.f + z * (1.f - sg));
  }

  // part: (N, C, 2) = per (n, c): sum gz, sum gz * xhat.   gx (+=, or = with overwrite_gx: 0 + d, the
  // same bits as a zeroed gx) may be null. y, when not null, gets fwd's y (apply's bits) from the first
  // pass, which reads x anyway: the fused norm-conv ops' recomputed forward without a pass of its own.
  // With silu, the first pass keeps gz in the thread's own scratch (thread_scratch.h: CG * S floats, its
  // own pages, not right after the other thread's, the layout that slowed the second thread in the far
  // state) so the second does not recompute the exps.
  static void bwd(const GroupNormShape& s, const float* x, const float* gamma, const float* beta, const float* mean,
                  const float* rstd, const float* gy, float* gx, float* part, bool overwrite_gx, float* y) {
    const int CG = s.C / s.G;
    const int64_t S = s.S, GS = CG * S;
    const profiler::Region region("group_norm.bwd");  // a span per thread (profiler.h)
    // Each thread its contiguous half, as fwd's owner-first shares (the tasks are alike, so no stealing):
    // this body moved into ShareQueue's lambda compiled to other gx bits (last bits, ~1 in 10^7, both
    // ISAs: the compiler fuses the xsimd products and sums into FMAs where it chooses), which would have
    // changed every trained model's bits; the loop with schedule(static) keeps them.
#pragma omp parallel for schedule(static) firstprivate(region)
    for (int64_t t = 0; t < int64_t(s.N) * s.G; ++t) {
      const int n = int(t / s.G), g = int(t % s.G);
      const int64_t base = t * GS;
      const float mu = mean[t], rs = rstd[t];
      // (CG, S): gz of this group; over gy's group when gx is gy's buffer (the fused norm-conv ops': that
      // group's gy is dead once its gz is made, and no fourth tensor's lines pass through the caches)
      float* gz_keep = !s.silu ? nullptr : gx == gy ? gx + base : conv3d_detail::thread_scratch(GS);
      double sum_gxhat = 0.0, sum_gxhat_xhat = 0.0;  // over the group
      for (int cg = 0; cg < CG; ++cg) {
        const int c = g * CG + cg;
        const float ga = gamma ? gamma[c] : 1.f, a = rs * ga, b = (beta ? beta[c] : 0.f) - mu * a;
        const float* xc = x + base + cg * S;
        const float* gyc = gy + base + cg * S;
        B acc_gz(0.f), acc_gz_xhat(0.f);
        int64_t i = 0;
        float* gzc = gz_keep + cg * S;
        float* yc = y ? y + base + cg * S : nullptr;
        for (; i + VB <= S; i += VB) {
          const B gz = yc ? gz_y_at(s, xc, gyc, i, a, b, yc) : gz_at(s, xc, gyc, i, a, b);
          if (s.silu) gz.store_unaligned(gzc + i);
          const B xhat = (B::load_unaligned(xc + i) - B(mu)) * B(rs);
          acc_gz += gz;
          acc_gz_xhat = xsimd::fma(gz, xhat, acc_gz_xhat);
        }
        double sgz = xsimd::hadd(acc_gz), sgzx = xsimd::hadd(acc_gz_xhat);
        for (; i < S; ++i) {
          if (yc) {
            const float z = xc[i] * a + b;
            yc[i] = s.silu ? z / (1.f + std::exp(-z)) : z;
          }
          const float gz = gz_scalar(s, xc[i], gyc[i], a, b);
          if (s.silu) gzc[i] = gz;
          sgz += gz;
          sgzx += double(gz) * (xc[i] - mu) * rs;
        }
        part[(int64_t(n) * s.C + c) * 2] = float(sgz);
        part[(int64_t(n) * s.C + c) * 2 + 1] = float(sgzx);
        sum_gxhat += sgz * ga;
        sum_gxhat_xhat += sgzx * ga;
      }
      if (!gx) continue;
      const float m1 = float(sum_gxhat / double(GS)), m2 = float(sum_gxhat_xhat / double(GS));
      for (int cg = 0; cg < CG; ++cg) {
        const int c = g * CG + cg;
        const float ga = gamma ? gamma[c] : 1.f;
        const float* xc = x + base + cg * S;
        // gz: kept from the first pass (silu) or gy itself
        const float* gzc = s.silu ? gz_keep + cg * S : gy + base + cg * S;
        float* gxc = gx + base + cg * S;
        // gx += rs * (gz * ga - m1 - xhat * m2), xhat = (x - mu) * rs
        int64_t i = 0;
        for (; i + VB <= S; i += VB) {
          const B gz = B::load_unaligned(gzc + i);
          const B xhat = (B::load_unaligned(xc + i) - B(mu)) * B(rs);
          const B d = B(rs) * (gz * B(ga) - B(m1) - xhat * B(m2));
          ((overwrite_gx ? B(0.f) : B::load_unaligned(gxc + i)) + d).store_unaligned(gxc + i);
        }
        for (; i < S; ++i) {
          const float gz = gzc[i];
          gxc[i] = (overwrite_gx ? 0.f : gxc[i]) + rs * (gz * ga - m1 - (xc[i] - mu) * rs * m2);
        }
      }
    }
  }
};

}  // namespace genudc::group_norm_detail
