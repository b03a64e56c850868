// Vectorised Gaussian fills (tensor/kernels/normal.h).
#include "normal.h"

#include <algorithm>
#include <cstring>
#include <xsimd/xsimd.hpp>

namespace genudc {
namespace {

using A = xsimd::fma3<xsimd::avx2>;
using F = xsimd::batch<float, A>;  // 8 lanes
using I = xsimd::batch<int32_t, A>;
using U = xsimd::batch<uint32_t, A>;

constexpr int kLanes = 8;             // generators per chunk; one step of all of them: 16 x 32 random bits
constexpr int kGroup = 2 * kLanes;    // floats per step
constexpr uint64_t kGolden = 0x9e3779b97f4a7c15ULL;  // splitmix64's increment

uint64_t splitmix64(uint64_t& x) {
  uint64_t z = (x += kGolden);
  z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
  z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
  return z ^ (z >> 31);
}

// kLanes xoshiro256** generators stepped together (the lane loops vectorise; * 5 and * 9 as shifts).
class Lanes {
 public:
  // Lane l of chunk c: splitmix64 outputs 4 (c kLanes + l) + 1 .. + 4 of the sequence started at seed.
  Lanes(uint64_t seed, int64_t chunk) {
    for (int l = 0; l < kLanes; ++l) {
      uint64_t x = seed + kGolden * 4 * uint64_t(chunk * kLanes + l);
      for (auto& w : s_) w[l] = splitmix64(x);
    }
  }
  void next(uint64_t* out) {
    for (int l = 0; l < kLanes; ++l) {
      const uint64_t x = s_[1][l] + (s_[1][l] << 2);  // s1 * 5
      const uint64_t r = rotl(x, 7);
      out[l] = r + (r << 3);  // * 9
      const uint64_t t = s_[1][l] << 17;
      s_[2][l] ^= s_[0][l];
      s_[3][l] ^= s_[1][l];
      s_[1][l] ^= s_[2][l];
      s_[0][l] ^= s_[3][l];
      s_[2][l] ^= t;
      s_[3][l] = rotl(s_[3][l], 45);
    }
  }

 private:
  static uint64_t rotl(uint64_t x, int k) { return (x << k) | (x >> (64 - k)); }
  uint64_t s_[4][kLanes];
};

// 16 values from 16 random 32-bit words: Box-Muller on (u1, u2) = (words 0-7, words 8-15).
void box_muller(const uint32_t* w, float mean, float stddev, float* out) {
  const I k1 = xsimd::bitwise_cast<I>(U::load_unaligned(w) >> 1);      // 31 bits
  const I k2 = xsimd::bitwise_cast<I>(U::load_unaligned(w + 8) >> 8);  // 24 bits
  // (k + 1/2) / 2^31 in (0, 1]: the top 64 values of k round to 1 (r = 0), k = 0 gives the largest r.
  const F u1 = (xsimd::to_float(k1) + F(0.5f)) * F(1.0f / 2147483648.0f);
  const F theta = xsimd::to_float(k2) * F(6.28318530717958647692f / 16777216.0f);  // [0, 2 pi)
  const F r = xsimd::sqrt(F(-2.0f) * xsimd::log(u1));
  const auto [s, c] = xsimd::sincos(theta);
  xsimd::fma(F(stddev), r * c, F(mean)).store_unaligned(out);
  xsimd::fma(F(stddev), r * s, F(mean)).store_unaligned(out + kLanes);
}

void fill_chunk(float* out, int64_t n, uint64_t seed, int64_t chunk, float mean, float stddev) {
  Lanes lanes(seed, chunk);
  uint64_t bits[kLanes];
  uint32_t words[kGroup];
  for (int64_t i = 0; i < n; i += kGroup) {
    lanes.next(bits);
    std::memcpy(words, bits, sizeof(words));
    if (n - i >= kGroup) {
      box_muller(words, mean, stddev, out + i);
    } else {  // the tail: a whole group, then its first n - i values
      float last[kGroup];
      box_muller(words, mean, stddev, last);
      std::copy(last, last + (n - i), out + i);
    }
  }
}

}  // namespace

void normal_fill(float* out, int64_t n, uint64_t seed, float mean, float stddev) {
  const int64_t chunks = (n + kNormalChunk - 1) / kNormalChunk;
#pragma omp parallel for schedule(static) if (chunks >= 8)
  for (int64_t c = 0; c < chunks; ++c) {
    const int64_t first = c * kNormalChunk;
    fill_chunk(out + first, std::min(kNormalChunk, n - first), seed, c, mean, stddev);
  }
}

}  // namespace genudc
