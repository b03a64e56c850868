// MMD / COV / 1-NNA on constructed distance matrices; JSD on constructed sets.
#include <catch2/catch.hpp>
#include <cmath>

#include "eval/distribution.h"
#include "eval/jsd.h"

using namespace genudc;

namespace {

// Distance matrices of 1-D point sets: |x - y|.
std::vector<double> abs_matrix(const std::vector<double>& a, const std::vector<double>& b) {
  std::vector<double> d;
  for (double x : a)
    for (double y : b) d.push_back(std::abs(x - y));
  return d;
}

double nna_1d(const std::vector<double>& ref, const std::vector<double>& gen) {
  return one_nna(abs_matrix(ref, ref), abs_matrix(gen, gen), abs_matrix(gen, ref), int(gen.size()), int(ref.size()));
}

}  // namespace

TEST_CASE("mmd/cov: constructed matrix", "[metrics]") {
  // 3 generated x 4 reference.
  const std::vector<double> d = {
      1.0, 5.0, 2.0, 9.0,  //
      3.0, 4.0, 0.5, 8.0,  //
      2.0, 6.0, 7.0, 7.0,  // ties between ref 2 and 3 are irrelevant: argmin is ref 0
  };
  const MmdCov r = mmd_cov(d, 3, 4);
  REQUIRE(r.mmd == Approx((1.0 + 4.0 + 0.5 + 7.0) / 4));  // column minima
  REQUIRE(r.cov == Approx(2.0 / 4));                        // nearest refs: 0, 2, 0
  // Argmin ties go to the lowest index.
  const MmdCov t = mmd_cov({1, 1, 1, 1}, 1, 4);
  REQUIRE(t.cov == Approx(0.25));
  REQUIRE_THROWS_AS(mmd_cov(d, 4, 4), std::invalid_argument);
}

TEST_CASE("1-NNA: constructed cases and the tie rule", "[metrics]") {
  const std::vector<double> ref = {0, 1.5, 3, 7, 8.25};
  std::vector<double> far = ref;
  for (double& x : far) x += 1000;
  REQUIRE(nna_1d(ref, far) == Approx(1.0));  // a set against itself shifted far away
  REQUIRE(nna_1d(ref, ref) == Approx(0.5));  // identical sets (tie rule: duplicates vote with the point)
  // Hand-computed, one tie: R = {0, 2, 10}, G = {1, 11, 12}.
  //   R0 -> G1, R2 -> G1, R10 -> G11: wrong; G1 -> R0 = R2 (both other): wrong;
  //   G11 -> R10 = G12 (one each): half; G12 -> G11: right.  (0 + 0 + 0 + 0 + 0.5 + 1) / 6.
  REQUIRE(nna_1d({0, 2, 10}, {1, 11, 12}) == Approx(1.5 / 6));
  // Points on a circle in the pattern R R G G ...: every nearest distance is tied between one
  // same-set and one other-set point -> exactly 0.5.
  std::vector<double> cr, cg;
  const int n = 24;
  std::vector<std::array<double, 2>> pr, pg;
  for (int i = 0; i < n; ++i) {
    const double a = 2 * M_PI * i / n;
    ((i / 2) % 2 == 0 ? pr : pg).push_back({std::cos(a), std::sin(a)});
  }
  auto mat = [](const std::vector<std::array<double, 2>>& a, const std::vector<std::array<double, 2>>& b) {
    std::vector<double> d;
    for (const auto& p : a)
      for (const auto& q : b) d.push_back(std::round(1e9 * std::hypot(p[0] - q[0], p[1] - q[1])) / 1e9);
    return d;
  };
  REQUIRE(one_nna(mat(pr, pr), mat(pg, pg), mat(pg, pr), int(pg.size()), int(pr.size())) == Approx(0.5));
}

TEST_CASE("novelty: copies, fresh draws and the hand-computed threshold", "[metrics]") {
  // References on a line, spacing 1 apart except one close pair: leave-one-out distances
  // {0.25, 0.25, 1, 1, 1, 1, 1, 1, 1, 1} (10 references: 10th percentile = 0.25, median 1).
  std::vector<double> ref = {0, 0.25};
  for (int i = 1; i <= 8; ++i) ref.push_back(0.25 + i);
  const std::vector<double> d_rr = abs_matrix(ref, ref);
  // Copies: every generated shape on a reference (nearest distance 0).
  const std::vector<double> copies = {ref[3], ref[5], ref[7]};
  const Novelty c = novelty(d_rr, abs_matrix(copies, ref), 3, 10);
  REQUIRE(c.copy_threshold == Approx(0.25));
  REQUIRE(c.nn_ref_median == Approx(1.0));
  REQUIRE(c.nn_gen_median == 0.0);
  REQUIRE(c.ratio == 0.0);
  REQUIRE(c.copy_share == 1.0);
  // Halfway between references: nearest distance 0.5 each, no copies, ratio 0.5; one at 0.1 from a
  // reference is a copy (0.1 < 0.25).
  const std::vector<double> mid = {1.75, 2.75, 3.75, 4.35};
  const Novelty m = novelty(d_rr, abs_matrix(mid, ref), 4, 10);
  const std::vector<double> want = {0.5, 0.5, 0.5, 0.1};
  for (size_t i = 0; i < want.size(); ++i) REQUIRE(m.nn_gen[i] == Approx(want[i]));
  REQUIRE(m.nn_gen_median == Approx(0.5));
  REQUIRE(m.ratio == Approx(0.5));
  REQUIRE(m.copy_share == Approx(0.25));
  REQUIRE_THROWS_AS(novelty({0}, {0}, 1, 1), std::invalid_argument);
  REQUIRE_THROWS_AS(novelty(d_rr, abs_matrix(mid, ref), 3, 10), std::invalid_argument);
}

TEST_CASE("jsd: identical = 0, disjoint = 1, hand-computed mixture", "[metrics]") {
  const PointCloud a = {{0.1f, 0.2f, -0.1f}, {0.3f, 0.0f, 0.1f}, {-0.2f, -0.2f, 0.2f}};
  REQUIRE(jsd_between_sets({a, a}, {a, a}) == Approx(0).margin(1e-12));
  const PointCloud left = {{-0.3f, 0, 0}, {-0.25f, 0.02f, 0}}, right = {{0.3f, 0, 0}, {0.25f, 0.02f, 0}};
  REQUIRE(jsd_between_sets({left}, {right}) == Approx(1).epsilon(1e-12));
  // P = (1, 0), Q = (1/2, 1/2): JSD = H(3/4, 1/4) - 1/2.
  const PointCloud p = {{0.1f, 0.1f, 0.1f}}, q = {{0.1f, 0.1f, 0.1f}, {-0.3f, 0.1f, 0.1f}};
  const double h = -0.75 * std::log2(0.75) - 0.25 * std::log2(0.25);
  REQUIRE(jsd_between_sets({p}, {q}) == Approx(h - 0.5).epsilon(1e-12));
  // Points far outside the ball still count (they snap to the outer shell).
  const PointCloud outside = {{10, 0.01f, 0.02f}};
  const std::vector<int64_t> c = jsd_grid_counts({outside, a});
  int64_t total = 0;
  for (int64_t v : c) total += v;
  REQUIRE(total == 4);
}

TEST_CASE("jsd: the grid is the 28^3 lattice inside the radius-0.5 ball", "[metrics]") {
  // x = i/27 - 0.5 = (2i - 27)/54, so |g| <= 0.5  <=>  sum (2i - 27)^2 <= 27^2, counted in integers.
  int kept = 0;
  for (int i = 0; i < 28; ++i)
    for (int j = 0; j < 28; ++j)
      for (int k = 0; k < 28; ++k)
        kept += (2 * i - 27) * (2 * i - 27) + (2 * j - 27) * (2 * j - 27) + (2 * k - 27) * (2 * k - 27) <= 729;
  REQUIRE(jsd_grid_size() == kept);
}
