// Reference kernels of nearest upsampling x2 and average pooling x2 on (P, D, H, W) planes
// (P = N * C), templated on T. The float ops run these same loops, parallel over planes.
#pragma once
#include <cstdint>

namespace genudc {

// x: (P, D, H, W) -> y: (P, 2D, 2H, 2W), y[p, z, y, x] = x[p, z/2, y/2, x/2]
template <class T>
void upsample2x_fwd_ref(int64_t P, int64_t D, int64_t H, int64_t W, const T* x, T* y) {
  const int64_t OH = 2 * H, OW = 2 * W;
#pragma omp parallel for schedule(static) if (P * D * H * W > 32768)
  for (int64_t p = 0; p < P; ++p)
    for (int64_t oz = 0; oz < 2 * D; ++oz)
      for (int64_t oy = 0; oy < OH; ++oy) {
        const T* xr = x + ((p * D + oz / 2) * H + oy / 2) * W;
        T* yr = y + ((p * 2 * D + oz) * OH + oy) * OW;
        for (int64_t ox = 0; ox < OW; ++ox) yr[ox] = xr[ox / 2];
      }
}

// gx (P, D, H, W) += sum of gy over each 2x2x2 block
template <class T>
void upsample2x_bwd_ref(int64_t P, int64_t D, int64_t H, int64_t W, const T* gy, T* gx) {
  const int64_t OH = 2 * H, OW = 2 * W;
#pragma omp parallel for schedule(static) if (P * D * H * W > 32768)
  for (int64_t p = 0; p < P; ++p)
    for (int64_t z = 0; z < D; ++z)
      for (int64_t yy = 0; yy < H; ++yy)
        for (int64_t xx = 0; xx < W; ++xx) {
          T s = 0;
          for (int dz = 0; dz < 2; ++dz)
            for (int dy = 0; dy < 2; ++dy)
              for (int dx = 0; dx < 2; ++dx)
                s += gy[((p * 2 * D + 2 * z + dz) * OH + 2 * yy + dy) * OW + 2 * xx + dx];
          gx[((p * D + z) * H + yy) * W + xx] += s;
        }
}

// x: (P, D, H, W), even extents -> y: (P, D/2, H/2, W/2), the mean of each 2x2x2 block
template <class T>
void avgpool2x_fwd_ref(int64_t P, int64_t D, int64_t H, int64_t W, const T* x, T* y) {
  const int64_t OD = D / 2, OH = H / 2, OW = W / 2;
#pragma omp parallel for schedule(static) if (P * D * H * W > 32768)
  for (int64_t p = 0; p < P; ++p)
    for (int64_t z = 0; z < OD; ++z)
      for (int64_t yy = 0; yy < OH; ++yy)
        for (int64_t xx = 0; xx < OW; ++xx) {
          T s = 0;
          for (int dz = 0; dz < 2; ++dz)
            for (int dy = 0; dy < 2; ++dy)
              for (int dx = 0; dx < 2; ++dx) s += x[((p * D + 2 * z + dz) * H + 2 * yy + dy) * W + 2 * xx + dx];
          y[((p * OD + z) * OH + yy) * OW + xx] = s * T(0.125);
        }
}

// gx (P, D, H, W) += gy / 8 spread over each block
template <class T>
void avgpool2x_bwd_ref(int64_t P, int64_t D, int64_t H, int64_t W, const T* gy, T* gx) {
  const int64_t OD = D / 2, OH = H / 2, OW = W / 2;
#pragma omp parallel for schedule(static) if (P * D * H * W > 32768)
  for (int64_t p = 0; p < P; ++p)
    for (int64_t z = 0; z < D; ++z)
      for (int64_t yy = 0; yy < H; ++yy) {
        const T* gr = gy + ((p * OD + z / 2) * OH + yy / 2) * OW;
        T* xr = gx + ((p * D + z) * H + yy) * W;
        for (int64_t xx = 0; xx < W; ++xx) xr[xx] += gr[xx / 2] * T(0.125);
      }
}

}  // namespace genudc
