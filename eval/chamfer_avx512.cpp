// Chamfer minima kernel, AVX-512 (16 lanes). Compiled with the AVX-512 flags; chosen at run time.
#include <immintrin.h>

#include <cmath>

#include "chamfer.h"

namespace genudc::detail {

// Tile: 64 points of b live in registers (4 vectors of x, y, z) with their running minima; every
// point of a is broadcast against them. a's running minima are kept per lane in `scratch`
// (na x 16) and reduced across lanes once at the end, so no na x nb matrix is ever built.
void chamfer_minima_avx512(const float* ax, const float* ay, const float* az, int na, const float* bx, const float* by,
                           const float* bz, int nb, float* min_a, float* min_b, float* scratch) {
  const __m512 inf = _mm512_set1_ps(INFINITY);
  for (int i = 0; i < na; ++i) _mm512_storeu_ps(scratch + 16 * i, inf);
  for (int j = 0; j < nb; j += 64) {
    __m512 qx[4], qy[4], qz[4], mb[4];
    for (int k = 0; k < 4; ++k) {
      qx[k] = _mm512_loadu_ps(bx + j + 16 * k);
      qy[k] = _mm512_loadu_ps(by + j + 16 * k);
      qz[k] = _mm512_loadu_ps(bz + j + 16 * k);
      mb[k] = inf;
    }
    for (int i = 0; i < na; ++i) {
      const __m512 px = _mm512_set1_ps(ax[i]), py = _mm512_set1_ps(ay[i]), pz = _mm512_set1_ps(az[i]);
      __m512 d[4];
      for (int k = 0; k < 4; ++k) {
        const __m512 dx = _mm512_sub_ps(px, qx[k]), dy = _mm512_sub_ps(py, qy[k]), dz = _mm512_sub_ps(pz, qz[k]);
        d[k] = _mm512_fmadd_ps(dz, dz, _mm512_fmadd_ps(dy, dy, _mm512_mul_ps(dx, dx)));
        mb[k] = _mm512_min_ps(mb[k], d[k]);
      }
      const __m512 m = _mm512_min_ps(_mm512_min_ps(d[0], d[1]), _mm512_min_ps(d[2], d[3]));
      float* acc = scratch + 16 * i;
      _mm512_storeu_ps(acc, _mm512_min_ps(_mm512_loadu_ps(acc), m));
    }
    for (int k = 0; k < 4; ++k) _mm512_storeu_ps(min_b + j + 16 * k, mb[k]);
  }
  for (int i = 0; i < na; ++i) min_a[i] = _mm512_reduce_min_ps(_mm512_loadu_ps(scratch + 16 * i));
}

}  // namespace genudc::detail
