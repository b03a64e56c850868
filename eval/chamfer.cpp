#include "chamfer.h"

#include <immintrin.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

#include "tensor/cpu.h"

namespace genudc {

double chamfer_reference(const PointCloud& a, const PointCloud& b) {
  if (a.empty() || b.empty()) throw std::invalid_argument("chamfer: empty point cloud");
  auto directional = [](const PointCloud& p, const PointCloud& q) {
    double sum = 0;
    for (const Vec3f& u : p) {
      double best = std::numeric_limits<double>::infinity();
      for (const Vec3f& v : q) {
        const double dx = double(u[0]) - v[0], dy = double(u[1]) - v[1], dz = double(u[2]) - v[2];
        best = std::min(best, dx * dx + dy * dy + dz * dz);
      }
      sum += best;
    }
    return sum / double(p.size());
  };
  return directional(a, b) + directional(b, a);
}

ChamferCloud chamfer_prepare(const PointCloud& pc) {
  if (pc.empty()) throw std::invalid_argument("chamfer: empty point cloud");
  check_cloud(pc, "chamfer");
  ChamferCloud c;
  c.n = int(pc.size());
  const size_t padded = (pc.size() + ChamferCloud::kChamferPad - 1) / ChamferCloud::kChamferPad * ChamferCloud::kChamferPad;
  // Padding: far enough never to be a nearest neighbour, small enough that its square is finite.
  const float far = 1e15f;
  c.x.assign(padded, far);
  c.y.assign(padded, far);
  c.z.assign(padded, far);
  for (size_t i = 0; i < pc.size(); ++i) {
    c.x[i] = pc[i][0];
    c.y[i] = pc[i][1];
    c.z[i] = pc[i][2];
  }
  return c;
}

namespace detail {

// AVX2 (8 lanes): the same tile as the AVX-512 kernel with 16 points of b per tile (16 ymm registers).
void chamfer_minima_avx2(const float* ax, const float* ay, const float* az, int na, const float* bx, const float* by,
                         const float* bz, int nb, float* min_a, float* min_b, float* scratch) {
  const __m256 inf = _mm256_set1_ps(INFINITY);
  for (int i = 0; i < na; ++i) _mm256_storeu_ps(scratch + 8 * i, inf);
  for (int j = 0; j < nb; j += 16) {
    const __m256 qx0 = _mm256_loadu_ps(bx + j), qx1 = _mm256_loadu_ps(bx + j + 8);
    const __m256 qy0 = _mm256_loadu_ps(by + j), qy1 = _mm256_loadu_ps(by + j + 8);
    const __m256 qz0 = _mm256_loadu_ps(bz + j), qz1 = _mm256_loadu_ps(bz + j + 8);
    __m256 mb0 = inf, mb1 = inf;
    for (int i = 0; i < na; ++i) {
      const __m256 px = _mm256_broadcast_ss(ax + i), py = _mm256_broadcast_ss(ay + i), pz = _mm256_broadcast_ss(az + i);
      __m256 dx = _mm256_sub_ps(px, qx0), dy = _mm256_sub_ps(py, qy0), dz = _mm256_sub_ps(pz, qz0);
      const __m256 d0 = _mm256_fmadd_ps(dz, dz, _mm256_fmadd_ps(dy, dy, _mm256_mul_ps(dx, dx)));
      dx = _mm256_sub_ps(px, qx1);
      dy = _mm256_sub_ps(py, qy1);
      dz = _mm256_sub_ps(pz, qz1);
      const __m256 d1 = _mm256_fmadd_ps(dz, dz, _mm256_fmadd_ps(dy, dy, _mm256_mul_ps(dx, dx)));
      mb0 = _mm256_min_ps(mb0, d0);
      mb1 = _mm256_min_ps(mb1, d1);
      float* acc = scratch + 8 * i;
      _mm256_storeu_ps(acc, _mm256_min_ps(_mm256_loadu_ps(acc), _mm256_min_ps(d0, d1)));
    }
    _mm256_storeu_ps(min_b + j, mb0);
    _mm256_storeu_ps(min_b + j + 8, mb1);
  }
  for (int i = 0; i < na; ++i) {
    float lanes[8];
    _mm256_storeu_ps(lanes, _mm256_loadu_ps(scratch + 8 * i));
    min_a[i] = *std::min_element(lanes, lanes + 8);
  }
}

}  // namespace detail

void chamfer_minima(const ChamferCloud& a, const ChamferCloud& b, std::vector<float>& min_a, std::vector<float>& min_b) {
  if (a.n <= 0 || b.n <= 0) throw std::invalid_argument("chamfer: empty point cloud");
  thread_local std::vector<float> scratch, mb;
  scratch.resize(size_t(a.n) * 16);
  mb.resize(b.x.size());
  min_a.resize(a.n);
  const auto kernel = best_isa() == Isa::avx512 ? detail::chamfer_minima_avx512 : detail::chamfer_minima_avx2;
  kernel(a.x.data(), a.y.data(), a.z.data(), a.n, b.x.data(), b.y.data(), b.z.data(), int(b.x.size()), min_a.data(),
         mb.data(), scratch.data());
  min_b.assign(mb.begin(), mb.begin() + b.n);
}

double chamfer(const ChamferCloud& a, const ChamferCloud& b) {
  thread_local std::vector<float> min_a, min_b;
  chamfer_minima(a, b, min_a, min_b);
  double sa = 0, sb = 0;
  for (float v : min_a) sa += v;
  for (float v : min_b) sb += v;
  return sa / a.n + sb / b.n;
}

std::vector<double> chamfer_matrix(const std::vector<ChamferCloud>& a, const std::vector<ChamferCloud>& b, bool same_set,
                                   Progress* progress) {
  return pairwise_matrix(int(a.size()), int(b.size()), same_set, [&](int i, int j) { return chamfer(a[i], b[j]); },
                         progress);
}

}  // namespace genudc
