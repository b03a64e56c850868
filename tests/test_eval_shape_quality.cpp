// Sample quality: cleanliness of meshes with floating pieces, and the upright test on shapes turned
// by known rotations.
#include <catch2/catch.hpp>

#include "eval/shape_quality.h"
#include "tensor/rng.h"
#include "train/synth.h"
#include "udc/surface_sample.h"

using namespace genudc;

namespace {
PointCloud chair_cloud(uint64_t seed) {
  Rng rng(seed);
  TriMesh m = synth_shape_indexed("chair", 7, int64_t(seed));
  PointCloud pc = sample_surface(m, 2048, rng);
  normalize_cloud(pc, Normalization::paper, true);
  return pc;
}
}  // namespace

TEST_CASE("shape quality: cleanliness counts the area of small pieces", "[eval][quality]") {
  TriMesh clean, dirty;
  add_box(clean, {0, 0, 0}, {1, 1, 1});
  dirty = clean;
  add_box(dirty, {3, 3, 3}, {3.1, 3.1, 3.1});  // 0.06 of area 6: 1 % of the whole
  const Cleanliness c = cleanliness({clean, dirty, clean});
  REQUIRE(c.small_area_fraction.size() == 3);
  CHECK(c.small_area_fraction[0] == 0.0);
  CHECK(c.small_area_fraction[1] == Approx(0.06 / 6.06));
  CHECK(c.median == 0.0);
  CHECK(c.mean == Approx(0.06 / 6.06 / 3));
  CHECK(c.share_at_most_1pct == 1.0);
  add_box(dirty, {5, 5, 5}, {5.2, 5.2, 5.2});
  CHECK(cleanliness({dirty}).share_at_most_1pct == 0.0);
}

TEST_CASE("shape quality: upright finds where a turned chair's up points", "[eval][quality]") {
  std::vector<PointCloud> ref;
  for (uint64_t s = 1; s <= 6; ++s) ref.push_back(chair_cloud(s));
  std::vector<PointCloud> gen;
  for (uint64_t s = 11; s <= 14; ++s) gen.push_back(chair_cloud(s));
  std::vector<int> up;
  CHECK(upright_fraction(gen, ref, 1, &up) == 1.0);
  for (int u : up) CHECK(u == 2);
  // Lay them down: (x, y, z) -> (y, -x, z) puts the chair's up (+y) along +x; and upside down.
  std::vector<PointCloud> lying = gen, flipped = gen;
  for (PointCloud& pc : lying)
    for (Vec3f& p : pc) p = {p[1], -p[0], p[2]};
  for (PointCloud& pc : flipped)
    for (Vec3f& p : pc) p = {p[0], -p[1], -p[2]};
  CHECK(upright_fraction(lying, ref, 1, &up) == 0.0);
  for (int u : up) CHECK(u == 0);  // +x
  CHECK(upright_fraction(flipped, ref, 1, &up) == 0.0);
  for (int u : up) CHECK(u == 3);  // -y
}
