// GroupNorm (+ fused SiLU) SIMD kernels (both ISAs) against the reference: spatial sizes below, at
// and above the vector width (tails), one and several channels per group, N > 1, null affine,
// outputs pre-filled with NaN, gradients accumulated onto random values (or gx overwritten: the bits of
// accumulating onto zeros; or written over gy's buffer); apply, and bwd's y, against fwd's y, bit for
// bit; every benchmarked shape (bench/op_shapes.h).
#include <catch2/catch.hpp>

#include <cmath>
#include <cstring>
#include <vector>

#include "bench/op_shapes.h"
#include "tensor/cpu.h"
#include "tensor/kernels/group_norm.h"
#include "test_kernels_util.h"

using namespace genudc;
using namespace genudc::testing;

namespace {

bool same_bits(const std::vector<float>& a, const std::vector<float>& b) {
  return a.size() == b.size() && std::memcmp(a.data(), b.data(), a.size() * sizeof(float)) == 0;
}

void check_group_norm(Isa isa, const GroupNormShape& s, bool affine, Rng& rng) {
  INFO(isa_name(isa) << " N" << s.N << " C" << s.C << " G" << s.G << " S" << s.S << " silu " << s.silu << " affine "
                     << affine);
  const size_t n = size_t(s.N) * s.C * s.S, ng = size_t(s.N) * s.G;
  const auto x = random_vec<float>(n, rng, -2.0, 3.0), gy = random_vec<float>(n, rng);
  const auto gamma = random_vec<float>(s.C, rng), beta = random_vec<float>(s.C, rng);
  const float* ga = affine ? gamma.data() : nullptr;
  const float* be = affine ? beta.data() : nullptr;
  std::vector<float> y_ref(n), m_ref(ng), r_ref(ng), y(n, NAN), m(ng, NAN), r(ng, NAN);
  group_norm_fwd_ref<float>(s, x.data(), ga, be, y_ref.data(), m_ref.data(), r_ref.data());
  REQUIRE(group_norm_fwd_simd(isa, s, x.data(), ga, be, y.data(), m.data(), r.data()));
  GENUDC_CHECK_CLOSE(y, y_ref, 1e-5, 1e-5);
  GENUDC_CHECK_CLOSE(m, m_ref, 1e-6, 1e-5);
  GENUDC_CHECK_CLOSE(r, r_ref, 1e-6, 1e-5);
  std::vector<float> y_apply(n, NAN);  // y again from fwd's statistics: fwd's bits
  REQUIRE(group_norm_apply_simd(isa, s, x.data(), ga, be, m.data(), r.data(), y_apply.data()));
  REQUIRE(same_bits(y_apply, y));
  const auto gx0 = random_vec<float>(n, rng), gg0 = random_vec<float>(s.C, rng), gb0 = random_vec<float>(s.C, rng);
  auto gx_ref = gx0, gx = gx0, gg_ref = gg0, gg = gg0, gb_ref = gb0, gb = gb0;
  group_norm_bwd_ref<float>(s, x.data(), ga, be, m_ref.data(), r_ref.data(), gy.data(), gx_ref.data(), gg_ref.data(),
                            gb_ref.data());
  REQUIRE(group_norm_bwd_simd(isa, s, x.data(), ga, be, m_ref.data(), r_ref.data(), gy.data(), gx.data(), gg.data(),
                              gb.data()));
  GENUDC_CHECK_CLOSE(gx, gx_ref, 1e-5, 1e-4);
  GENUDC_CHECK_CLOSE(gg, gg_ref, 1e-4, 1e-4);
  GENUDC_CHECK_CLOSE(gb, gb_ref, 1e-4, 1e-4);
  // overwrite_gx over NaN: the bits of accumulating onto zeros (ggamma, gbeta still accumulate)
  std::vector<float> gx_zero(n, 0.f), gx_over(n, NAN), gg_over = gg0, gb_over = gb0;
  gg = gg0, gb = gb0;
  REQUIRE(group_norm_bwd_simd(isa, s, x.data(), ga, be, m_ref.data(), r_ref.data(), gy.data(), gx_zero.data(),
                              gg.data(), gb.data()));
  REQUIRE(group_norm_bwd_simd(isa, s, x.data(), ga, be, m_ref.data(), r_ref.data(), gy.data(), gx_over.data(),
                              gg_over.data(), gb_over.data(), true));
  REQUIRE(same_bits(gx_over, gx_zero));
  REQUIRE(same_bits(gg_over, gg));
  REQUIRE(same_bits(gb_over, gb));
  // gx written over gy's own buffer (the fused norm-conv ops' d loss / d a; with silu gz is kept there
  // too): the bits of a separate gx
  auto gy_in = gy, gg_in = gg0, gb_in = gb0;
  REQUIRE(group_norm_bwd_simd(isa, s, x.data(), ga, be, m_ref.data(), r_ref.data(), gy_in.data(), gy_in.data(),
                              gg_in.data(), gb_in.data(), true));
  REQUIRE(same_bits(gy_in, gx_over));
  REQUIRE(same_bits(gg_in, gg_over));
  REQUIRE(same_bits(gb_in, gb_over));
  // bwd writing y too (the fused norm-conv ops' backward): fwd's y and the same gradients, bit for bit
  std::vector<float> y_bwd(n, NAN);
  auto gx_y = gx0, gg_y = gg0, gb_y = gb0;
  gx = gx0, gg = gg0, gb = gb0;
  REQUIRE(group_norm_bwd_simd(isa, s, x.data(), ga, be, m.data(), r.data(), gy.data(), gx.data(), gg.data(),
                              gb.data()));
  REQUIRE(group_norm_bwd_simd(isa, s, x.data(), ga, be, m.data(), r.data(), gy.data(), gx_y.data(), gg_y.data(),
                              gb_y.data(), false, y_bwd.data()));
  REQUIRE(same_bits(y_bwd, y));
  REQUIRE(same_bits(gx_y, gx));
  REQUIRE(same_bits(gg_y, gg));
  REQUIRE(same_bits(gb_y, gb));
}

}  // namespace

TEST_CASE("kernels group_norm: SIMD matches the reference (tails, groups, silu, null affine)", "[kernels][group_norm]") {
  Rng rng(31);
  for (Isa isa : isas_here())
    for (const GroupNormShape base : {GroupNormShape{2, 6, 3, 5, 1e-5f, false}, GroupNormShape{1, 8, 8, 16, 1e-5f, false},
                                      GroupNormShape{2, 12, 4, 37, 1e-5f, false}, GroupNormShape{1, 4, 1, 125, 1e-3f, false}})
      for (bool silu : {false, true})
        for (bool affine : {true, false}) {
          GroupNormShape s = base;
          s.silu = silu;
          check_group_norm(isa, s, affine, rng);
        }
}

TEST_CASE("kernels group_norm: every shape genudc bench ops measures, at full size", "[kernels][group_norm]") {
  Rng rng(32);
  for (const auto& g : bench_group_norm_shapes()) {
    INFO(g.name);
    for (Isa isa : isas_here()) check_group_norm(isa, g.shape, true, rng);
  }
}

TEST_CASE("kernels group_norm: the dispatched kernels give the same bits on 1 and 2 threads", "[kernels][group_norm]") {
  // the diffusion's 8^3 latent (split over the threads) and its 4^3 one (one thread), with and without SiLU
  Rng rng(33);
  for (const GroupNormShape base : {GroupNormShape{8, 32, 8, 512, 1e-5f, false}, GroupNormShape{8, 64, 8, 64, 1e-5f, false},
                                    GroupNormShape{3, 12, 4, 37, 1e-5f, false}})
    for (bool silu : {false, true}) {
      GroupNormShape s = base;
      s.silu = silu;
      const size_t n = size_t(s.N) * s.C * s.S, ng = size_t(s.N) * s.G;
      const auto x = random_vec<float>(n, rng, -2.0, 3.0), gy = random_vec<float>(n, rng);
      const auto gamma = random_vec<float>(s.C, rng), beta = random_vec<float>(s.C, rng);
      std::vector<float> out[2];
      const int threads = num_threads();
      for (int t : {1, 2}) {
        set_num_threads(t);
        std::vector<float> y(n), m(ng), r(ng), gx(n, 0.5f), gg(s.C, 0.f), gb(s.C, 0.f);
        group_norm_fwd(s, x.data(), gamma.data(), beta.data(), y.data(), m.data(), r.data());
        group_norm_bwd(s, x.data(), gamma.data(), beta.data(), m.data(), r.data(), gy.data(), gx.data(), gg.data(),
                       gb.data());
        for (const auto* v : {&y, &m, &r, &gx, &gg, &gb}) out[t - 1].insert(out[t - 1].end(), v->begin(), v->end());
      }
      set_num_threads(threads);
      INFO("N" << s.N << " C" << s.C << " S" << s.S << " silu " << s.silu);
      REQUIRE(out[0] == out[1]);
    }
}
