// The 1-D transforms of Winograd F(2, 3) (Lavin & Gray 2016), applied along each axis of a 4^3 tile
// (a[i * 16 + j * 4 + k], axis stride 16, 4 or 1) for the 3-D F(2x2x2, 3x3x3):
//   input   B^T (4x4): d (4) -> (d0 - d2, d1 + d2, d2 - d1, d1 - d3)
//   weights G   (4x3): g (3) -> (g0, (g0 + g1 + g2) / 2, (g0 - g1 + g2) / 2, g2)
//   output  A^T (2x4): m (4) -> (m0 + m1 + m2, m1 - m2 - m3)
// so that for a 1-D correlation y_i = sum_k d_{i+k} g_k (i < 2): y = A^T [(G g) . (B^T d)].
// The input transform runs along i, then j, then k (winograd_simd.h: input_run, by x-columns of the
// tile), the output transform along k, then j, then i (output_tile); the weights' along kw, then kh, then kd.
// V is a float, an xsimd batch or a lane array (anything with + and -, and * float for the weights).
#pragma once

namespace genudc::winograd_detail {

// a[0], a[s], a[2s], a[3s] <- B^T (a[0], a[s], a[2s], a[3s])
template <class V>
inline void input_1d(V* a, int s) {
  const V d0 = a[0], d1 = a[s], d2 = a[2 * s], d3 = a[3 * s];
  a[0] = d0 - d2, a[s] = d1 + d2, a[2 * s] = d2 - d1, a[3 * s] = d1 - d3;
}

// Output K of B^T (d(0), d(1), d(2), d(3)) (input_1d's a[K s]), calling d for the two inputs it reads only
template <int K, class F>
inline auto input_at(F d) {
  if constexpr (K == 0)
    return d(0) - d(2);
  else if constexpr (K == 1)
    return d(1) + d(2);
  else if constexpr (K == 2)
    return d(2) - d(1);
  else
    return d(1) - d(3);
}

// u[0], u[s], u[2s], u[3s] <- G (g[0], g[gs], g[2gs])
template <class V>
inline void weights_1d(const V* g, int gs, V* u, int s) {
  const V g0 = g[0], g1 = g[gs], g2 = g[2 * gs];
  u[0] = g0, u[s] = (g0 + g1 + g2) * 0.5f, u[2 * s] = (g0 - g1 + g2) * 0.5f, u[3 * s] = g2;
}

// y[0], y[ys] <- A^T (m[0], m[ms], m[2ms], m[3ms])
template <class V>
inline void output_1d(const V* m, int ms, V* y, int ys) {
  const V m1 = m[ms], m2 = m[2 * ms];
  y[0] = m[0] + m1 + m2, y[ys] = m1 - m2 - m[3 * ms];
}

// G g G^T along each axis: g (27, [kd][kh][kw]) -> u (64)
template <class V>
inline void weights_3d(const V* g, V* u) {
  V t1[3 * 3 * 4], t2[3 * 4 * 4];
  for (int ab = 0; ab < 9; ++ab) weights_1d(g + 3 * ab, 1, t1 + 4 * ab, 1);     // along kw: [a][b][4]
  for (int a = 0; a < 3; ++a)
    for (int k = 0; k < 4; ++k) weights_1d(t1 + 12 * a + k, 4, t2 + 16 * a + k, 4);  // along kh: [a][4][4]
  for (int jk = 0; jk < 16; ++jk) weights_1d(t2 + jk, 16, u + jk, 16);           // along kd: [4][4][4]
}

}  // namespace genudc::winograd_detail
