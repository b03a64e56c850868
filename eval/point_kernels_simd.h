// The SIMD drivers of point_kernels.h over the xsimd Arch (instantiated in point_kernels_avx2.cpp and
// point_kernels_avx512.cpp). Each computes what its reference computes, in the same floating-point
// operations: a distance is one sub per axis and fma(dz, dz, fma(dy, dy, dx * dx)); minima are exact.
#pragma once
#include <algorithm>
#include <cmath>
#include <xsimd/xsimd.hpp>

#include "point_kernels.h"

namespace genudc::point_kernels_detail {

template <class Arch>
struct PointSimd {
  using B = xsimd::batch<float, Arch>;
  static constexpr int VB = int(B::size);
  // Chamfer tile: kTile vectors of b (with their running minima) stay in registers: 64 points in 4
  // zmm on AVX-512, 16 points in 2 ymm on AVX2 (16 registers).
  static constexpr int kTile = VB == 16 ? 4 : 2;

  // a * b + c rounded once. xsimd 8.1 has a fused fma for fma3<avx2> but not for avx512 (there it
  // falls back to a * b + c, rounded twice), so the AVX-512 instantiation calls the instruction.
  static B fmadd(const B& a, const B& b, const B& c) {
#ifdef __AVX512F__
    if constexpr (VB == 16) return B(_mm512_fmadd_ps(a, b, c));
#endif
    return xsimd::fma(a, b, c);
  }

  static B squared_distance(const B& px, const B& py, const B& pz, const B& qx, const B& qy, const B& qz) {
    const B dx = px - qx, dy = py - qy, dz = pz - qz;
    return fmadd(dz, dz, fmadd(dy, dy, dx * dx));
  }

  static B lane_indices() {
    alignas(64) float j[VB];
    for (int l = 0; l < VB; ++l) j[l] = float(l);
    return B::load_aligned(j);
  }

  // Lanes (running smallest m1 with its index arg, running second m2) -> TwoMin: the smallest value,
  // the lowest index attaining it, and the smallest of the rest. Indices are exact in float (< 2^24).
  static TwoMin reduce(const B& m1, const B& m2, const B& arg) {
    alignas(64) float a1[VB], a2[VB], ai[VB];
    m1.store_aligned(a1);
    m2.store_aligned(a2);
    arg.store_aligned(ai);
    TwoMin r{*std::min_element(a1, a1 + VB), INFINITY, 0};
    int lane = -1;
    for (int l = 0; l < VB; ++l)
      if (a1[l] == r.best && (lane < 0 || ai[l] < ai[lane])) lane = l;
    r.arg = int(ai[lane]);
    for (int l = 0; l < VB; ++l) {
      r.second = std::fmin(r.second, a2[l]);
      if (l != lane) r.second = std::fmin(r.second, a1[l]);
    }
    return r;
  }

  // The running (m1, arg, m2) of lane values v with indices j.
  static void fold(const B& v, const B& j, B& m1, B& m2, B& arg) {
    arg = xsimd::select(v < m1, j, arg);
    m2 = xsimd::min(m2, xsimd::max(m1, v));
    m1 = xsimd::min(m1, v);
  }

  static void distance_row(float px, float py, float pz, const float* bx, const float* by, const float* bz, int m,
                           float* out) {
    const B x(px), y(py), z(pz);
    for (int j = 0; j < m; j += VB)
      xsimd::sqrt(squared_distance(x, y, z, B::load_unaligned(bx + j), B::load_unaligned(by + j), B::load_unaligned(bz + j)))
          .store_unaligned(out + j);
  }

  static TwoMin row_two_min(const float* cost, const float* price, int n, float* values) {
    B m1(INFINITY), m2(INFINITY), arg(0.f), j = lane_indices();
    for (int k = 0; k < n; k += VB, j += B(float(VB))) {
      const B v = B::load_unaligned(cost + k) + B::load_unaligned(price + k);
      v.store_unaligned(values + k);
      fold(v, j, m1, m2, arg);
    }
    return reduce(m1, m2, arg);
  }

  static void chamfer_minima(const float* ax, const float* ay, const float* az, int na, const float* bx, const float* by,
                             const float* bz, int nb, float* min_a, float* min_b, float* scratch) {
    const B inf(INFINITY);
    for (int i = 0; i < na; ++i) inf.store_unaligned(scratch + VB * i);  // a's running minima, per lane
    for (int j = 0; j < nb; j += kTile * VB) {
      B qx[kTile], qy[kTile], qz[kTile], mb[kTile];
      for (int t = 0; t < kTile; ++t) {
        qx[t] = B::load_unaligned(bx + j + VB * t);
        qy[t] = B::load_unaligned(by + j + VB * t);
        qz[t] = B::load_unaligned(bz + j + VB * t);
        mb[t] = inf;
      }
      for (int i = 0; i < na; ++i) {
        const B px(ax[i]), py(ay[i]), pz(az[i]);
        B m = inf;
        for (int t = 0; t < kTile; ++t) {
          const B d = squared_distance(px, py, pz, qx[t], qy[t], qz[t]);
          mb[t] = xsimd::min(mb[t], d);
          m = xsimd::min(m, d);
        }
        float* acc = scratch + VB * i;
        xsimd::min(B::load_unaligned(acc), m).store_unaligned(acc);
      }
      for (int t = 0; t < kTile; ++t) mb[t].store_unaligned(min_b + j + VB * t);
    }
    for (int i = 0; i < na; ++i) min_a[i] = *std::min_element(scratch + VB * i, scratch + VB * (i + 1));
  }
};

}  // namespace genudc::point_kernels_detail
