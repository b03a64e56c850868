// Augmentation by the 48 cube symmetries: the augmented (F, V) must describe exactly the mirrored /
// permuted surface. The surface is compared as the set of quads (4 cube vertices around each flagged
// inner edge, in grid units), extracted here independently of the augmentation code.
#include <catch2/catch.hpp>
#include <algorithm>
#include <cmath>
#include <set>

#include "tensor/rng.h"
#include "train/augment.h"
#include "udc/extract.h"
#include "udc/udc_grid.h"

using namespace genudc;

namespace {

using P3 = std::array<double, 3>;
using Quad = std::array<std::array<long, 3>, 4>;  // corner positions * 2^16, sorted

std::array<long, 3> key(const P3& p) {
  return {std::lround(p[0] * 65536), std::lround(p[1] * 65536), std::lround(p[2] * 65536)};
}

// Quads of every flagged inner edge: F[c, node] with the two other node coordinates in [1, X).
std::vector<Quad> quads(int X, const std::vector<uint8_t>& F, const std::vector<float>& V,
                        const GridSymmetry* map = nullptr) {
  const int64_t n = X, n3 = n * n * n;
  std::vector<Quad> out;
  for (int c = 0; c < 3; ++c)
    for (int64_t i = 0; i < n; ++i)
      for (int64_t j = 0; j < n; ++j)
        for (int64_t k = 0; k < n; ++k) {
          const int64_t node[3] = {i, j, k};
          if (!F[size_t(c * n3 + (i * n + j) * n + k)]) continue;
          const int u = (c + 1) % 3, w = (c + 2) % 3;
          REQUIRE(node[u] >= 1);  // flags only on inner edges
          REQUIRE(node[w] >= 1);
          Quad q;
          for (int corner = 0; corner < 4; ++corner) {
            int64_t cube[3] = {i, j, k};
            cube[u] -= (corner & 1) ? 0 : 1;
            cube[w] -= (corner & 2) ? 0 : 1;
            const int64_t idx = (cube[0] * n + cube[1]) * n + cube[2];
            P3 p;
            for (int a = 0; a < 3; ++a) p[a] = double(cube[a]) + V[size_t(a * n3 + idx)];
            q[corner] = key(map ? map_point(*map, X, p) : p);
          }
          std::sort(q.begin(), q.end());
          out.push_back(q);
        }
  std::sort(out.begin(), out.end());
  return out;
}

// Random UDC arrays: flags on ~30% of the inner edges, V on a 1/64 lattice (exact under v -> 1 - v).
void random_grid(int X, Rng& rng, std::vector<uint8_t>& F, std::vector<float>& V) {
  const int64_t n = X, n3 = n * n * n;
  F.assign(size_t(3 * n3), 0);
  V.resize(size_t(3 * n3));
  for (auto& v : V) v = float(rng.below(65)) / 64.0f;
  for (int c = 0; c < 3; ++c)
    for (int64_t i = 0; i < n; ++i)
      for (int64_t j = 0; j < n; ++j)
        for (int64_t k = 0; k < n; ++k) {
          const int64_t node[3] = {i, j, k};
          const bool inner = node[(c + 1) % 3] >= 1 && node[(c + 2) % 3] >= 1;
          F[size_t(c * n3 + (i * n + j) * n + k)] = inner && rng.uniform() < 0.3f;
        }
}

}  // namespace

TEST_CASE("augment: the 48 symmetries are distinct, index 0 is the identity", "[train][augment]") {
  REQUIRE(grid_symmetry(0).is_identity());
  std::set<std::pair<std::array<int, 3>, std::array<bool, 3>>> seen;
  for (int i = 0; i < kNumGridSymmetries; ++i) seen.insert({grid_symmetry(i).perm, grid_symmetry(i).flip});
  REQUIRE(seen.size() == 48);
  REQUIRE_THROWS(grid_symmetry(48));
}

TEST_CASE("augment: the modes keep the up axis upright, mirror flips only the mirror axis", "[train][augment]") {
  const int X = 7;
  const std::array<double, 3> p{1.25, 2.5, 4.75};
  for (int up = 0; up < 3; ++up) {
    INFO("up axis " << up);
    const int side = (up + 1) % 3;
    REQUIRE(allowed_symmetries(AugmentMode::none, up, side) == std::vector<int>{0});
    REQUIRE(allowed_symmetries(AugmentMode::all, up, side).size() == 48);
    const std::vector<int> rot = allowed_symmetries(AugmentMode::up_rotations, up, side);
    const std::vector<int> mir = allowed_symmetries(AugmentMode::mirror, up, side);
    REQUIRE(rot.size() == 8);
    REQUIRE(mir.size() == 2);
    REQUIRE_THROWS(allowed_symmetries(AugmentMode::mirror, up, up));
    REQUIRE(rot.front() == 0);
    REQUIRE(mir.front() == 0);
    for (int s : rot) REQUIRE(map_point(grid_symmetry(s), X, p)[size_t(up)] == p[size_t(up)]);  // height kept
    for (size_t i = 1; i < mir.size(); ++i) {  // a mirror moves exactly one horizontal coordinate
      const std::array<double, 3> q = map_point(grid_symmetry(mir[i]), X, p);
      for (int a = 0; a < 3; ++a) REQUIRE((q[size_t(a)] != p[size_t(a)]) == (a == side));
    }
    for (int s : mir) REQUIRE(std::find(rot.begin(), rot.end(), s) != rot.end());
  }
  for (const char* name : {"none", "mirror", "up-rotations", "all"}) REQUIRE(augment_mode_name(parse_augment_mode(name)) == name);
  REQUIRE_THROWS_WITH(parse_augment_mode("sideways"), "unknown augmentation 'sideways' (known: none, mirror, up-rotations, all)");
}

TEST_CASE("augment: every symmetry of (F, V) gives the mapped surface", "[train][augment]") {
  for (int X : {4, 5}) {
    Rng rng{uint64_t(X)};
    std::vector<uint8_t> F, F2;
    std::vector<float> V, V2;
    random_grid(X, rng, F, V);
    for (int s = 0; s < kNumGridSymmetries; ++s) {
      INFO("X " << X << " symmetry " << s);
      const GridSymmetry sym = grid_symmetry(s);
      apply_symmetry(sym, X, F, V, F2, V2);
      REQUIRE(std::count(F2.begin(), F2.end(), 1) == std::count(F.begin(), F.end(), 1));
      REQUIRE(quads(X, F2, V2) == quads(X, F, V, &sym));
      for (float v : V2) REQUIRE((v >= 0.0f && v <= 1.0f));
    }
  }
}

TEST_CASE("augment: a flip applied twice is the identity, bit for bit", "[train][augment]") {
  const int X = 6;
  Rng rng(9);
  std::vector<uint8_t> F, F1, F2;
  std::vector<float> V, V1, V2;
  random_grid(X, rng, F, V);
  for (int s = 1; s < 8; ++s) {  // pure flips are involutions
    apply_symmetry(grid_symmetry(s), X, F, V, F1, V1);
    REQUIRE(F1 != F);
    apply_symmetry(grid_symmetry(s), X, F1, V1, F2, V2);
    REQUIRE(F2 == F);
    REQUIRE(V2 == V);
  }
  std::vector<uint8_t> small(10);
  REQUIRE_THROWS(apply_symmetry(grid_symmetry(1), X, small, V, F1, V1));
}

TEST_CASE("augment: extracting an augmented grid gives the mirrored, permuted mesh", "[train][augment]") {
  const int X = 7;
  Rng rng(21);
  std::vector<uint8_t> F;
  std::vector<float> V;
  random_grid(X, rng, F, V);
  UdcGrid g;
  g.X = X;
  g.F = F;
  g.V = V;
  ExtractOptions eo;
  eo.grid_units = true;
  const TriMesh base = extract_mesh(g, eo);
  REQUIRE(!base.faces.empty());
  for (int s : {1, 2, 4, 7, 8, 13, 22, 47}) {
    INFO("symmetry " << s);
    const GridSymmetry sym = grid_symmetry(s);
    UdcGrid a = g;
    apply_symmetry(sym, X, g.F, g.V, a.F, a.V);
    const TriMesh m = extract_mesh(a, eo);
    REQUIRE(m.faces.size() == base.faces.size());
    std::multiset<std::array<long, 3>> want, got;
    for (const Vec3d& v : base.vertices) want.insert(key(map_point(sym, X, {v[0], v[1], v[2]})));
    for (const Vec3d& v : m.vertices) got.insert(key({v[0], v[1], v[2]}));
    REQUIRE(got == want);
  }
}
