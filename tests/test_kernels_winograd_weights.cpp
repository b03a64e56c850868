// The Winograd weight transforms (winograd_weights_*, winograd.h: WeightsJob) against a scalar model of
// the same arithmetic: per (source i, destination o) kernel, weights_3d of its 27 taps (transposed:
// w[i][o] flipped), zero past the channels; the pairs rounded by bf16_pair. Same bits everywhere,
// denormal, infinite and NaN weights included, forward and transposed, channel tails, positions with
// and without the extra cache line, stored normally and non-temporally, 1 and 2 threads.
// No FP contraction in this file: the model's products by 1/2 are not fused, as in the kernels.
#pragma GCC optimize("fp-contract=off")
#include <catch2/catch.hpp>

#include <omp.h>

#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>
#include <vector>

#include "tensor/cpu.h"
#include "tensor/kernels/bf16.h"
#include "tensor/kernels/winograd.h"
#include "tensor/kernels/winograd_transform.h"
#include "test_kernels_util.h"

using namespace genudc;
using namespace genudc::testing;
using namespace genudc::winograd_detail;

namespace {

// u[pos * pos_stride + i * CoutP + o]; the gaps between positions keep their fill (-1), as the kernel
// leaves them untouched
std::vector<float> model(const WeightsJob& j, const std::vector<float>& w) {
  std::vector<float> u(kPositions * size_t(j.pos_stride), -1.f);
  const int Cin = j.transposed ? j.Co : j.Ci;  // the conv's input channels: w (Cout, Cin, 27)
  for (int i = 0; i < j.CinP; ++i)
    for (int o = 0; o < j.CoutP; ++o) {
      float g[27] = {}, t[kPositions];
      if (i < j.Ci && o < j.Co)
        for (int q = 0; q < 27; ++q)
          g[q] = j.transposed ? w[(size_t(i) * Cin + o) * 27 + 26 - q] : w[(size_t(o) * Cin + i) * 27 + q];
      weights_3d(g, t);
      for (int pos = 0; pos < kPositions; ++pos) u[pos * j.pos_stride + size_t(i) * j.CoutP + o] = t[pos];
    }
  return u;
}

// the pairs of u (positions j.pos_stride floats apart) at positions jp.pos_stride items apart
std::vector<uint32_t> pairs_model(const WeightsJob& j, const WeightsJob& jp, const std::vector<float>& u) {
  std::vector<uint32_t> u2(kPositions * size_t(jp.pos_stride), 0xdeadbeef);
  for (int pos = 0; pos < kPositions; ++pos)
    for (int ip = 0; ip < j.CinP / 2; ++ip)
      for (int o = 0; o < j.CoutP; ++o) {
        const float* at = u.data() + pos * j.pos_stride + size_t(2 * ip) * j.CoutP + o;
        u2[pos * jp.pos_stride + size_t(ip) * j.CoutP + o] = bf16_pair(at[0], at[j.CoutP]);
      }
  return u2;
}

// n items at a 64-byte boundary (the kernels store aligned vectors), filled
template <class T>
struct Aligned {
  std::vector<T> buf;
  T* data;
  Aligned(size_t n, T fill) : buf(n + 64 / sizeof(T), fill) {
    data = buf.data() + (64 - reinterpret_cast<uintptr_t>(buf.data()) % 64) % 64 / sizeof(T);
  }
};

// the same bits, or both NaN (whose payload and sign follow the operand order of commutative sums)
bool same_bits(const float* a, const std::vector<float>& b) {
  for (size_t k = 0; k < b.size(); ++k)
    if (std::memcmp(&a[k], &b[k], 4) != 0 && !(std::isnan(a[k]) && std::isnan(b[k]))) return false;
  return true;
}
bool same_bits(const uint32_t* a, const std::vector<uint32_t>& b) {
  const auto nan = [](uint32_t h) { return (h & 0x7f80u) == 0x7f80u && (h & 0x7fu) != 0; };
  for (size_t k = 0; k < b.size(); ++k)
    for (const int shift : {0, 16}) {
      const uint32_t x = a[k] >> shift & 0xffffu, y = b[k] >> shift & 0xffffu;
      if (x != y && !(nan(x) && nan(y))) return false;
    }
  return true;
}

}  // namespace

TEST_CASE("kernels winograd weights: the scalar model's bits, fp32 and bf16 pairs", "[kernels][winograd]") {
  Rng rng(41);
  const int threads_before = omp_get_max_threads();
  struct Case {
    int Cin, Cout;
  };
  for (const Case c : {Case{16, 16}, Case{19, 24}, Case{33, 18}, Case{8, 40}, Case{48, 17}, Case{64, 64}, Case{40, 128}}) {
    std::vector<float> w = random_vec<float>(size_t(c.Cout) * c.Cin * 27, rng);
    // denormals (whose halves round), the smallest normals, infinities and NaN
    const float specials[] = {std::numeric_limits<float>::denorm_min() * 3, -std::numeric_limits<float>::min() * 1.5f,
                              std::numeric_limits<float>::min(), std::numeric_limits<float>::infinity(),
                              std::numeric_limits<float>::quiet_NaN(), 1e-39f};
    for (size_t k = 0; k < w.size(); k += 7) w[k] = specials[k / 7 % 6] * (k % 2 ? 1.f : -1.f);
    for (size_t k = 0; k < w.size(); k += 5 * 27)  // whole kernels near the smallest normal: halves round
      for (int q = 0; q < 27 && k + q < w.size(); ++q) w[k + q] = std::isfinite(w[k + q]) ? w[k + q] * 3e-38f : w[k + q];
    for (const bool transposed : {false, true})
      for (const int pad : {0, 16})
        for (const bool stream : {false, true})
          for (const int threads : {1, 2})
            for (const Isa isa : isas_here()) {
              INFO(c.Cin << " -> " << c.Cout << " transposed " << transposed << " pad " << pad << " stream " << stream
                         << " threads " << threads << " " << isa_name(isa));
              const int VB = isa == Isa::avx512 ? 16 : 8;
              WeightsJob j;
              j.w = w.data(), j.transposed = transposed, j.stream = stream;
              j.Ci = transposed ? c.Cout : c.Cin, j.Co = transposed ? c.Cin : c.Cout;
              j.CinP = (j.Ci + VB - 1) / VB * VB, j.CoutP = (j.Co + VB - 1) / VB * VB;
              j.pos_stride = int64_t(j.CinP) * j.CoutP + pad;
              const std::vector<float> want = model(j, w);
              Aligned<float> got(want.size(), -1.f);
              omp_set_num_threads(threads);
              (isa == Isa::avx512 ? winograd_weights_avx512 : winograd_weights_avx2)(j, got.data);
              CHECK(same_bits(got.data, want));
              if (!has_avx512_bf16() || isa != Isa::avx512) continue;
              WeightsJob jp = j;
              jp.pos_stride = int64_t(j.CinP / 2) * j.CoutP + pad;
              Aligned<uint32_t> got2(kPositions * size_t(jp.pos_stride), 0xdeadbeef);
              winograd_weight_pairs_avx512bf16(jp, got2.data);
              CHECK(same_bits(got2.data, pairs_model(j, jp, want)));
            }
  }
  omp_set_num_threads(threads_before);
}
