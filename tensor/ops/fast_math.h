// Branch-free float exp that auto-vectorises inside `#pragma omp simd` loops (libm's expf does not
// without -ffast-math). Cephes-style: x = n ln2 + r with |r| <= ln2/2 (Cody-Waite split of ln2),
// a degree-6 polynomial for e^r, 2^n from the exponent bits. Max relative error ~2 ulp.
// Out of range needs no select (which would stop the vectoriser): x is clamped to [-88, 89], where
// n = -127 makes the scale 0 (results below FLT_MIN flush to 0, from x < -87.336) and n = 128 makes
// it +inf (x >= 88.376 gives +inf; a true float overflow starts at 88.72). NaN passes the clamp and
// propagates through the arithmetic.
//
// exp_t<T> is the exp of the templated kernels: exp_fast in float (it vectorises; libm's expf does
// not), std::exp in double (the gradient checks' reference precision).
#pragma once
#include <cmath>
#include <cstdint>
#include <cstring>
#include <type_traits>

namespace genudc {

inline float exp_fast(float x) {
  const float xc = x > 89.0f ? 89.0f : (x < -88.0f ? -88.0f : x);
  // n = round(xc / ln2) with the 1.5 * 2^23 trick (round to nearest even, no libm call)
  constexpr float kShift = 12582912.0f;
  const float t = xc * 1.44269504088896341f + kShift;
  const float n = t - kShift;
  int32_t ti;
  std::memcpy(&ti, &t, sizeof ti);
  const int32_t ni = ti - 0x4B400000;  // the integer n, in [-127, 128]
  const float r = (xc - n * 0.693359375f) - n * -2.12194440e-4f;
  float p = 1.9875691500e-4f;
  p = p * r + 1.3981999507e-3f;
  p = p * r + 8.3334519073e-3f;
  p = p * r + 4.1665795894e-2f;
  p = p * r + 1.6666665459e-1f;
  p = p * r + 5.0000001201e-1f;
  const float er = p * r * r + r + 1.0f;
  // 2^n; 0 for n = -127, +inf for n = 128 (unsigned: a NaN's garbage n must not overflow a shift)
  const uint32_t bits = uint32_t(ni + 127) << 23;
  float scale;
  std::memcpy(&scale, &bits, sizeof scale);
  return er * scale;
}

template <class T>
inline T exp_t(T x) {
  if constexpr (std::is_same_v<T, float>)
    return exp_fast(x);
  else
    return std::exp(x);
}

}  // namespace genudc
