// Fused attention SIMD kernels (both ISAs) against the reference: token counts below, at and above
// the block (padded keys must be masked), channels below / above the vector width, B > 1, outputs
// pre-filled with NaN, gradients accumulated onto random values; every benchmarked shape
// (bench/op_shapes.h); and large scores (online softmax
// must rescale without overflow).
#include <catch2/catch.hpp>

#include <cmath>
#include <vector>

#include "bench/op_shapes.h"
#include "tensor/cpu.h"
#include "tensor/kernels/attention.h"
#include "test_kernels_util.h"

using namespace genudc;
using namespace genudc::testing;

namespace {

void check_attention(Isa isa, const AttentionShape& s, Rng& rng) {
  INFO(isa_name(isa) << " B" << s.B << " Dh" << s.Dh << " T" << s.T << " scale " << s.scale);
  const size_t n = size_t(s.B) * s.Dh * s.T, nt = size_t(s.B) * s.T;
  const auto q = random_vec<float>(n, rng), k = random_vec<float>(n, rng), v = random_vec<float>(n, rng);
  const auto go = random_vec<float>(n, rng);
  std::vector<float> o_ref(n), lse_ref(nt), o(n, NAN), lse(nt, NAN);
  attention_fwd_ref<float>(s, q.data(), k.data(), v.data(), o_ref.data(), lse_ref.data());
  REQUIRE(attention_fwd_simd(isa, s, q.data(), k.data(), v.data(), o.data(), lse.data()));
  GENUDC_CHECK_CLOSE(o, o_ref, 1e-5, 1e-4);
  GENUDC_CHECK_CLOSE(lse, lse_ref, 1e-5, 1e-5);
  const auto g0 = random_vec<float>(n, rng);
  auto gq_ref = g0, gk_ref = g0, gv_ref = g0, gq = g0, gk = g0, gv = g0;
  attention_bwd_ref<float>(s, q.data(), k.data(), v.data(), o_ref.data(), lse_ref.data(), go.data(), gq_ref.data(),
                           gk_ref.data(), gv_ref.data());
  REQUIRE(attention_bwd_simd(isa, s, q.data(), k.data(), v.data(), o_ref.data(), lse_ref.data(), go.data(), gq.data(),
                             gk.data(), gv.data()));
  GENUDC_CHECK_CLOSE(gq, gq_ref, 1e-4, 1e-4);
  GENUDC_CHECK_CLOSE(gk, gk_ref, 1e-4, 1e-4);
  GENUDC_CHECK_CLOSE(gv, gv_ref, 1e-4, 1e-4);
}

}  // namespace

TEST_CASE("kernels attention: fused SIMD matches the reference (blocks, tails, B > 1)", "[kernels][attention]") {
  Rng rng(41);
  for (Isa isa : isas_here())
    for (const AttentionShape s : {AttentionShape{1, 4, 7, 0.5f}, AttentionShape{2, 16, 96, 0.25f},
                                   AttentionShape{2, 19, 200, 0.23f}, AttentionShape{1, 8, 97, 3.0f}})
      check_attention(isa, s, rng);
}

TEST_CASE("kernels attention: every shape genudc bench ops measures, at its test size", "[kernels][attention]") {
  Rng rng(43);
  for (const auto& a : bench_attention_shapes()) {
    INFO(a.name);
    for (Isa isa : isas_here()) check_attention(isa, attention_test_size(a.shape), rng);
  }
}

TEST_CASE("kernels attention: large scores stay finite (online softmax rescaling)", "[kernels][attention]") {
  Rng rng(42);
  const AttentionShape s{1, 8, 300, 1.f};
  const size_t n = size_t(s.Dh) * s.T;
  const auto q = random_vec<float>(n, rng, -6, 6), k = random_vec<float>(n, rng, -6, 6), v = random_vec<float>(n, rng);
  std::vector<float> o_ref(n), lse_ref(s.T), o(n, NAN), lse(s.T, NAN);
  attention_fwd_ref<float>(s, q.data(), k.data(), v.data(), o_ref.data(), lse_ref.data());
  attention_fwd(s, q.data(), k.data(), v.data(), o.data(), lse.data());
  GENUDC_CHECK_CLOSE(o, o_ref, 1e-5, 1e-4);
  GENUDC_CHECK_CLOSE(lse, lse_ref, 1e-4, 1e-5);
}

// The backward runs one task per (b, key block) with per-thread dQ copies, or one task per b (B a
// multiple of the threads, or >= 4 per thread) straight into one copy: both against the reference
// at 1 and 2 threads (B = 3: per key block at 2 threads; B = 4, 16 with the tiny-32 latent's 64
// tokens: per b, and 64-token blocks), and per b at 2 threads gives the 1-thread bits.
TEST_CASE("kernels attention: backward per key block and per batch x head, 1 and 2 threads",
          "[kernels][attention][threads]") {
  const int threads = num_threads();
  for (Isa isa : isas_here())
    for (const AttentionShape s : {AttentionShape{3, 8, 130, 0.35f}, AttentionShape{4, 16, 64, 0.25f},
                                   AttentionShape{16, 32, 64, 0.18f}}) {
      std::vector<std::vector<float>> runs;
      for (int t : {1, 2}) {
        set_num_threads(t);
        Rng rng(47);
        check_attention(isa, s, rng);
        const size_t n = size_t(s.B) * s.Dh * s.T;
        const auto q = random_vec<float>(n, rng), k = random_vec<float>(n, rng), v = random_vec<float>(n, rng);
        const auto go = random_vec<float>(n, rng);
        std::vector<float> o(n), lse(size_t(s.B) * s.T), g(3 * n, 0.f);
        REQUIRE(attention_fwd_simd(isa, s, q.data(), k.data(), v.data(), o.data(), lse.data()));
        REQUIRE(attention_bwd_simd(isa, s, q.data(), k.data(), v.data(), o.data(), lse.data(), go.data(), g.data(),
                                   g.data() + n, g.data() + 2 * n));
        runs.push_back(g);
      }
      set_num_threads(threads);
      INFO(isa_name(isa) << " B" << s.B);
      if (s.B % 2 == 0) REQUIRE(runs[0] == runs[1]);
    }
}
