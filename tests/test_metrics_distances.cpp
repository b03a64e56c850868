// Chamfer and EMD against independent values; point-cloud reading; the pairwise-matrix driver.
#include <catch2/catch.hpp>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <numeric>

#include "tensor/cpu.h"
#include "tensor/fileio.h"
#include "tensor/rng.h"
#include "eval/chamfer.h"
#include "eval/emd.h"
#include "eval/point_kernels.h"
#include "test_kernels_util.h"
#include "npy_bytes.h"

using namespace genudc;

namespace {

bool quick() { return std::getenv("GENUDC_QUICK") != nullptr; }

PointCloud random_cloud(Rng& rng, int n, float lo = -1, float hi = 1) {
  PointCloud p(n);
  for (Vec3f& q : p)
    for (float& v : q) v = rng.uniform(lo, hi);
  return p;
}

// Points on two different surfaces (unit sphere vs cube surface): a shape-like pair for EMD.
void sphere_and_cube(Rng& rng, int n, PointCloud& sphere, PointCloud& cube) {
  sphere.resize(n);
  cube.resize(n);
  for (int i = 0; i < n; ++i) {
    float x = rng.normal(), y = rng.normal(), z = rng.normal();
    const float l = std::sqrt(x * x + y * y + z * z);
    sphere[i] = {x / l, y / l, z / l};
    const int f = int(rng.below(6));
    const float u = rng.uniform(-1, 1), v = rng.uniform(-1, 1), w = (f & 1) ? 1.f : -1.f;
    cube[i] = f / 2 == 0 ? Vec3f{w, u, v} : f / 2 == 1 ? Vec3f{u, w, v} : Vec3f{u, v, w};
  }
}

std::string tmp_path(const std::string& name) {
  const char* t = std::getenv("TMPDIR");
  return std::string(t ? t : "/tmp") + "/genudc_test_" + name;
}

void write_bytes(const std::string& path, const std::string& bytes) { write_file_atomic(path, bytes); }

std::string npy_bytes(const std::string& descr, const std::string& shape, const void* data, size_t nbytes) {
  return genudc::testing::npy_bytes(descr, shape, std::string(static_cast<const char*>(data), nbytes));
}

}  // namespace

TEST_CASE("chamfer: known values", "[metrics]") {
  // A = {0}, B = {(1,0,0), (0,2,0)}: A->B = 1, B->A = (1 + 4) / 2.
  const PointCloud a = {{0, 0, 0}}, b = {{1, 0, 0}, {0, 2, 0}};
  REQUIRE(chamfer_reference(a, b) == Approx(3.5));
  REQUIRE(chamfer(a, b) == Approx(3.5));
  // A unit grid and its copy shifted by t (|t| < 1/2): every nearest neighbour is the shifted twin.
  PointCloud g, h;
  const float t[3] = {0.1f, -0.2f, 0.05f};
  for (int x = 0; x < 5; ++x)
    for (int y = 0; y < 4; ++y)
      for (int z = 0; z < 3; ++z) {
        g.push_back({float(x), float(y), float(z)});
        h.push_back({x + t[0], y + t[1], z + t[2]});
      }
  const double expect = 2 * (0.1 * 0.1 + 0.2 * 0.2 + 0.05 * 0.05);
  REQUIRE(chamfer_reference(g, h) == Approx(expect).epsilon(1e-5));
  REQUIRE(chamfer(g, h) == Approx(expect).epsilon(1e-5));
  REQUIRE(chamfer(g, g) == 0);
}

// The Chamfer kernel of each ISA against the scalar reference, bit for bit (the same fma chain per
// squared distance), and the reference against a double brute force; sizes around the tile widths.
TEST_CASE("chamfer: SIMD kernels match the reference over a size sweep", "[metrics]") {
  Rng rng(7);
  const int sizes[] = {1, 2, 15, 16, 17, 63, 64, 65, 130, 301};
  double worst = 0;
  for (int na : sizes)
    for (int nb : sizes) {
      const PointCloud a = random_cloud(rng, na), b = random_cloud(rng, nb, -0.5f, 1.5f);
      const ChamferCloud ca = chamfer_prepare(a), cb = chamfer_prepare(b);
      const int mb = int(cb.x.size());
      auto run = [&](const PointKernels& k, std::vector<float>& min_a, std::vector<float>& min_b) {
        min_a.assign(na, NAN);
        min_b.assign(mb, NAN);
        std::vector<float> scratch(16 * size_t(na), NAN);
        k.chamfer_minima(ca.x.data(), ca.y.data(), ca.z.data(), na, cb.x.data(), cb.y.data(), cb.z.data(), mb,
                         min_a.data(), min_b.data(), scratch.data());
      };
      std::vector<float> ref_a, ref_b, min_a, min_b;
      run(point_kernels_ref(), ref_a, ref_b);
      for (Isa isa : testing::isas_here()) {
        INFO(isa_name(isa) << " na " << na << " nb " << nb);
        run(point_kernels(isa), min_a, min_b);
        REQUIRE(min_a == ref_a);
        REQUIRE(min_b == ref_b);
      }
      for (int i = 0; i < na; ++i) {  // the reference against a double brute force per point
        double best = INFINITY;
        for (int j = 0; j < nb; ++j) {
          const double dx = double(a[i][0]) - b[j][0], dy = double(a[i][1]) - b[j][1], dz = double(a[i][2]) - b[j][2];
          best = std::min(best, dx * dx + dy * dy + dz * dz);
        }
        worst = std::max(worst, std::abs(ref_a[i] - best) / (best + 1e-6));
      }
      REQUIRE(chamfer(ca, cb) == Approx(chamfer_reference(a, b)).epsilon(1e-5));
    }
  INFO("worst relative error of a per-point minimum: " << worst);
  REQUIRE(worst < 1e-4);
}

// Values drawn from a few levels so that ties (equal best, best = second) are common.
static std::vector<float> tied_values(Rng& rng, int n, int levels) {
  std::vector<float> v(n);
  for (float& x : v) x = float(int(rng.uniform(0, float(levels)))) * 0.25f;
  return v;
}

static void require_same(const TwoMin& got, const TwoMin& want) {
  REQUIRE(got.best == want.best);
  REQUIRE(got.second == want.second);
  REQUIRE(got.arg == want.arg);
}

// The auction kernels of each ISA against the scalar references over sizes around the vector widths
// and with many ties; results must be identical (the auction's bids then are).
TEST_CASE("emd: auction kernels match their references over a size sweep", "[metrics]") {
  Rng rng(17);
  const PointKernels& ref = point_kernels_ref();
  for (int n : {1, 2, 15, 16, 17, 31, 33, 64, 100, 257}) {
    const int m = (n + 15) / 16 * 16;
    for (int levels : {3, 50, 100000}) {
      std::vector<float> cost = tied_values(rng, m, levels), price = tied_values(rng, m, levels);
      for (int j = n; j < m; ++j) cost[j] = 1e15f;  // the padding, as the auction lays it out
      std::vector<float> values(m, NAN);
      const TwoMin row = ref.row_two_min(cost.data(), price.data(), m, values.data());
      // Collect below a threshold, with and without the early stop; two-min over an ascending list.
      const std::vector<float> taus{-1.f, row.best, row.second, 0.5f * (row.best + row.second) + 0.3f, 1e30f};
      std::vector<std::vector<uint16_t>> picks;
      for (int count : {0, 1, std::min(n, 5), std::min(n, 17), n}) {
        std::vector<uint16_t> pick;
        for (int j = 0; j < n && int(pick.size()) < count; ++j)
          if (n - j <= count - int(pick.size()) || rng.uniform(0, 1) < 0.5f) pick.push_back(uint16_t(j));
        picks.push_back(pick);
      }
      for (Isa isa : testing::isas_here()) {
        const PointKernels& k = point_kernels(isa);
        INFO(isa_name(isa) << " n " << n << " levels " << levels);
        std::vector<float> v(m, NAN);
        require_same(k.row_two_min(cost.data(), price.data(), m, v.data()), row);
        REQUIRE(v == values);
        for (float tau : taus)
          for (int limit : {0, 5, n}) {
            std::vector<uint16_t> idx_ref(limit + 16, 7777), idx(limit + 16, 7777);
            std::vector<float> c_ref(limit + 16, NAN), c(limit + 16, NAN);
            const int k_ref = ref.collect_below(values.data(), cost.data(), n, tau, limit, idx_ref.data(), c_ref.data());
            int expected = 0;
            for (int j = 0; j < n; ++j) expected += values[j] <= tau;
            INFO("tau " << tau << " limit " << limit);
            REQUIRE(k_ref == std::min(expected, limit + 1));
            for (int q = 0; q < std::min(k_ref, limit); ++q) REQUIRE(values[idx_ref[q]] <= tau);
            const int got = k.collect_below(values.data(), cost.data(), n, tau, limit, idx.data(), c.data());
            if (expected <= limit) {
              REQUIRE(got == expected);
              for (int q = 0; q < expected; ++q) {
                REQUIRE(idx[q] == idx_ref[q]);
                REQUIRE(c[q] == c_ref[q]);
              }
            } else {  // stopped early: a SIMD kernel may count up to 15 more
              REQUIRE(got > limit);
              REQUIRE(got <= std::min(expected, limit + 16));
            }
          }
        for (const std::vector<uint16_t>& pick : picks) {
          std::vector<float> pc(pick.size());
          for (size_t q = 0; q < pick.size(); ++q) pc[q] = cost[pick[q]];
          INFO("count " << pick.size());
          require_same(k.candidates_two_min(pc.data(), pick.data(), price.data(), int(pick.size())),
                       ref.candidates_two_min(pc.data(), pick.data(), price.data(), int(pick.size())));
        }
        // Distance rows, bit for bit.
        const PointCloud b = random_cloud(rng, m);
        std::vector<float> bx(m), by(m), bz(m), d_ref(m, NAN), d(m, NAN);
        for (int j = 0; j < m; ++j) bx[j] = b[j][0], by[j] = b[j][1], bz[j] = b[j][2];
        ref.distance_row(0.25f, -0.5f, 0.125f, bx.data(), by.data(), bz.data(), m, d_ref.data());
        k.distance_row(0.25f, -0.5f, 0.125f, bx.data(), by.data(), bz.data(), m, d.data());
        REQUIRE(d == d_ref);
      }
    }
  }
  // The reference row two-min and distance by hand.
  const float cost[16] = {3, 1, 2, 1, 5, 5, 5, 5, 5, 5, 5, 5, 5, 5, 5, 5}, price[16] = {};
  float values[16];
  require_same(ref.row_two_min(cost, price, 16, values), TwoMin{1, 1, 1});
  const float bx[16] = {3}, by[16] = {4}, bz[16] = {0};
  float d[16];
  ref.distance_row(0, 0, 0, bx, by, bz, 16, d);
  REQUIRE(d[0] == 5.0f);
}

TEST_CASE("emd: exact assignment equals brute force over all permutations", "[metrics]") {
  Rng rng(11);
  for (int n = 1; n <= 7; ++n)
    for (int rep = 0; rep < 4; ++rep) {
      std::vector<double> cost(size_t(n) * n);
      for (double& c : cost) c = rep == 0 ? double(rng.below(4)) : rng.uniform_double();  // rep 0: many ties
      std::vector<int> perm(n);
      std::iota(perm.begin(), perm.end(), 0);
      double best = INFINITY;
      do {
        double s = 0;
        for (int i = 0; i < n; ++i) s += cost[size_t(i) * n + perm[i]];
        best = std::min(best, s);
      } while (std::next_permutation(perm.begin(), perm.end()));
      std::vector<int> match;
      const double got = assignment_exact(cost, n, &match);
      REQUIRE(got == Approx(best).margin(1e-12));
      std::vector<int> sorted = match;  // a permutation whose cost is the returned total
      std::sort(sorted.begin(), sorted.end());
      double s = 0;
      for (int i = 0; i < n; ++i) {
        REQUIRE(sorted[i] == i);
        s += cost[size_t(i) * n + match[i]];
      }
      REQUIRE(s == Approx(got).margin(1e-12));
    }
  // And on point clouds (EMD = mean Euclidean distance of the best bijection).
  for (int n = 2; n <= 6; ++n) {
    const PointCloud a = random_cloud(rng, n), b = random_cloud(rng, n);
    std::vector<int> perm(n);
    std::iota(perm.begin(), perm.end(), 0);
    double best = INFINITY;
    do {
      double s = 0;
      for (int i = 0; i < n; ++i) {
        const double dx = double(a[i][0]) - b[perm[i]][0], dy = double(a[i][1]) - b[perm[i]][1],
                     dz = double(a[i][2]) - b[perm[i]][2];
        s += std::sqrt(dx * dx + dy * dy + dz * dz);
      }
      best = std::min(best, s / n);
    } while (std::next_permutation(perm.begin(), perm.end()));
    REQUIRE(emd_exact(a, b) == Approx(best).epsilon(1e-12));
    REQUIRE(emd_auction(a, b) == Approx(best).epsilon(1e-3));
  }
}

TEST_CASE("emd: known values (permutation, translation)", "[metrics]") {
  Rng rng(3);
  const PointCloud a = random_cloud(rng, 200);
  PointCloud shuffled = a, moved = a;
  for (size_t i = shuffled.size() - 1; i > 0; --i) std::swap(shuffled[i], shuffled[rng.below(i + 1)]);
  const float t[3] = {0.3f, -0.1f, 0.2f};
  for (Vec3f& p : moved)
    for (int k = 0; k < 3; ++k) p[k] += t[k];
  // Any bijection has mean |a - b| >= |mean(a - b)| = |t|, and the identity attains it.
  const double norm_t = std::sqrt(0.3 * 0.3 + 0.1 * 0.1 + 0.2 * 0.2);
  REQUIRE(emd_exact(a, shuffled) == Approx(0).margin(1e-12));
  REQUIRE(emd_exact(a, moved) == Approx(norm_t).epsilon(1e-6));
  AuctionStats st;
  REQUIRE(emd_auction(a, shuffled, {}, &st) <= st.eps_final);
  REQUIRE(emd_auction(a, moved, {}, &st) == Approx(norm_t).margin(st.eps_final));
  REQUIRE_THROWS_AS(emd_exact(a, random_cloud(rng, 10)), std::invalid_argument);
}

TEST_CASE("emd: auction is within its bound of exact on 2048-point shapes", "[metrics]") {
  const int n = quick() ? 512 : 2048;
  Rng rng(5);
  PointCloud sphere, cube;
  sphere_and_cube(rng, n, sphere, cube);
  const double exact = emd_exact(sphere, cube);
  AuctionStats st;
  const double approx = emd_auction(sphere, cube, {}, &st);
  const double rel = (approx - exact) / exact;
  INFO("n " << n << " exact " << exact << " auction " << approx << " relative error " << rel << " bound eps_final "
            << st.eps_final << " phases " << st.phases << " bids/n " << double(st.bids) / n);
  REQUIRE(approx >= exact - 1e-6);               // float costs; never meaningfully below the optimum
  REQUIRE(approx - exact <= st.eps_final + 1e-6);  // the auction's guarantee
  REQUIRE(rel < 1e-3);                           // the stated accuracy (docs/eval.md)
}

// The plain dense auction (every bid scans its whole row of a stored cost matrix), written
// independently of the library's candidate-list version, with the same float arithmetic, bid order,
// tie rule and coarse warm start (docs/eval.md). Phases eps_start, eps_start / factor, ... eps_end,
// from the prices in `price`; returns the object of each person.
static std::vector<int> dense_auction(const PointCloud& a, const PointCloud& b, std::vector<float>& price, double eps_start,
                                      double eps_end, double factor) {
  const int n = int(a.size());
  std::vector<float> cost(size_t(n) * n);
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j) {
      const float dx = a[i][0] - b[j][0], dy = a[i][1] - b[j][1], dz = a[i][2] - b[j][2];
      cost[size_t(i) * n + j] = std::sqrt(std::fma(dz, dz, std::fma(dy, dy, dx * dx)));
    }
  std::vector<int> owner(n), assigned(n);
  double eps = std::max(eps_start, eps_end);
  for (;;) {
    std::fill(owner.begin(), owner.end(), -1);
    std::vector<int> stack;
    for (int i = n - 1; i >= 0; --i) stack.push_back(i);
    while (!stack.empty()) {
      const int i = stack.back();
      stack.pop_back();
      float best = INFINITY, second = INFINITY;
      int arg = -1;
      for (int j = 0; j < n; ++j) {
        const float v = cost[size_t(i) * n + j] + price[j];
        if (v < best) {
          second = best;
          best = v;
          arg = j;
        } else if (v < second) {
          second = v;
        }
      }
      price[arg] += (second - best) + float(eps);
      if (owner[arg] >= 0) stack.push_back(owner[arg]);
      owner[arg] = i;
      assigned[i] = arg;
    }
    if (eps <= eps_end) break;
    eps = std::max(eps / factor, eps_end);
  }
  return assigned;
}

static double dense_emd(const PointCloud& a, const PointCloud& b, const AuctionOptions& opt) {
  const int n = int(a.size());
  double lo[3] = {INFINITY, INFINITY, INFINITY}, hi[3] = {-INFINITY, -INFINITY, -INFINITY};
  for (int j = 0; j < n; ++j)
    for (int k = 0; k < 3; ++k) {
      lo[k] = std::min({lo[k], double(a[j][k]), double(b[j][k])});
      hi[k] = std::max({hi[k], double(a[j][k]), double(b[j][k])});
    }
  const double diameter = std::sqrt((hi[0] - lo[0]) * (hi[0] - lo[0]) + (hi[1] - lo[1]) * (hi[1] - lo[1]) +
                                    (hi[2] - lo[2]) * (hi[2] - lo[2]));
  const double eps_final = opt.eps_final_rel * diameter, eps_coarse = std::max(opt.coarse_eps_rel * diameter, eps_final);
  double eps = std::max(diameter / opt.eps_factor, eps_final);
  std::vector<float> price(n, 0.f);
  const int nc = opt.coarse_ratio > 1 ? n / opt.coarse_ratio : 0;
  if (nc >= 64 && eps_coarse < eps) {  // warm start: evenly strided subsamples, prices extended 1-Lipschitz
    PointCloud ac, bc;
    for (int k = 0; k < nc; ++k) {
      ac.push_back(a[size_t(k) * n / nc]);
      bc.push_back(b[size_t(k) * n / nc]);
    }
    std::vector<float> coarse(nc, 0.f);
    dense_auction(ac, bc, coarse, eps, eps_coarse, opt.eps_factor);
    for (int j = 0; j < n; ++j) {
      price[j] = -INFINITY;
      for (int k = 0; k < nc; ++k) {
        const float dx = b[j][0] - bc[k][0], dy = b[j][1] - bc[k][1], dz = b[j][2] - bc[k][2];
        price[j] = std::max(price[j], coarse[k] - std::sqrt(std::fma(dz, dz, std::fma(dy, dy, dx * dx))));
      }
    }
    const float lowest = *std::min_element(price.begin(), price.end());
    for (float& p : price) p -= lowest;
    eps = eps_coarse;
  }
  const std::vector<int> assigned = dense_auction(a, b, price, eps, eps_final, opt.eps_factor);
  double total = 0;
  for (int i = 0; i < n; ++i) {
    const double dx = double(a[i][0]) - b[assigned[i]][0], dy = double(a[i][1]) - b[assigned[i]][1],
                 dz = double(a[i][2]) - b[assigned[i]][2];
    total += std::sqrt(dx * dx + dy * dy + dz * dz);
  }
  return total / n;
}

TEST_CASE("emd: candidate-list auction makes exactly the dense auction's bids", "[metrics]") {
  Rng rng(21);
  for (int n : {5, 33, 300, 700}) {  // 700: the coarse warm start (700 / 8 >= 64 points) runs
    PointCloud sphere, cube;
    sphere_and_cube(rng, n, sphere, cube);
    for (int coarse_ratio : {8, 1})
      for (double rel : {5e-4, 1e-2}) {
        AuctionOptions opt;
        opt.eps_final_rel = rel;
        opt.coarse_ratio = coarse_ratio;
        AuctionStats st;
        const double fast = emd_auction(sphere, cube, opt, &st);
        INFO("n " << n << " coarse_ratio " << coarse_ratio << " eps_final_rel " << rel << " bids " << st.bids
                  << " coarse bids " << st.coarse_bids << " full rescans " << st.full_scans);
        REQUIRE((st.coarse_bids > 0) == (n == 700 && coarse_ratio == 8));
        REQUIRE(fast == dense_emd(sphere, cube, opt));  // bit for bit
      }
  }
}

TEST_CASE("metrics: pairwise matrices are deterministic across thread counts", "[metrics]") {
  Rng rng(9);
  std::vector<PointCloud> set;
  for (int i = 0; i < 6; ++i) set.push_back(random_cloud(rng, 100 + 13 * i));
  std::vector<ChamferCloud> prepared;
  for (const PointCloud& p : set) prepared.push_back(chamfer_prepare(p));
  const int saved = num_threads();
  set_num_threads(1);
  const std::vector<double> one = chamfer_matrix(prepared, prepared, true);
  set_num_threads(2);
  const std::vector<double> two = chamfer_matrix(prepared, prepared, true);
  set_num_threads(saved);
  REQUIRE(one == two);
  for (int i = 0; i < 6; ++i) {
    REQUIRE(one[i * 6 + i] == 0);
    for (int j = 0; j < 6; ++j) REQUIRE(one[i * 6 + j] == one[j * 6 + i]);
  }
  REQUIRE(one[1] == Approx(chamfer_reference(set[0], set[1])).epsilon(1e-5));
  std::vector<PointCloud> emd_set(set.begin(), set.begin() + 3);
  for (PointCloud& p : emd_set) p.resize(100);
  const std::vector<double> e1 = emd_matrix(emd_set, emd_set, true, EmdMethod::auction);
  const std::vector<double> e2 = emd_matrix(emd_set, emd_set, true, EmdMethod::auction);
  REQUIRE(e1 == e2);
  REQUIRE(e1[1] == Approx(emd_exact(emd_set[0], emd_set[1])).epsilon(1e-3));
}

TEST_CASE("pointcloud: .npy and .xyz are read and validated", "[metrics]") {
  const float f4[6] = {1, 2, 3, 4, 5, 6};
  const double f8[6] = {-1, -2, -3, 0.5, 0.25, 0.125};
  const std::string p4 = tmp_path("pc4.npy"), p8 = tmp_path("pc8.npy"), px = tmp_path("pc.xyz");
  write_bytes(p4, npy_bytes("<f4", "(2, 3)", f4, sizeof f4));
  write_bytes(p8, npy_bytes("<f8", "(2, 3)", f8, sizeof f8));
  write_bytes(px, "# comment\n1 2 3 0 0 1\n\n4.5, 5, 6\n");
  const PointCloud a = read_point_cloud(p4), b = read_point_cloud(p8), c = read_point_cloud(px);
  REQUIRE(a.size() == 2);
  REQUIRE(a[1][2] == 6);
  REQUIRE(b[1][2] == 0.125f);
  REQUIRE(c.size() == 2);
  REQUIRE(c[1][0] == 4.5f);
  // The in-memory parse (what read_point_cloud runs on the file's bytes; the fuzz target's entry).
  REQUIRE(parse_point_cloud(read_file_bytes(p8), true, "mem.npy") == b);
  REQUIRE(parse_point_cloud(read_file_bytes(px), false, "mem.xyz") == c);
  REQUIRE_THROWS_WITH(parse_point_cloud(read_file_bytes(px), true, "mem.npy"), Catch::StartsWith("mem.npy: ") &&
                                                                                   Catch::Contains("magic"));
  const std::string bad = tmp_path("bad.npy");
  auto expect_error = [&](const std::string& bytes, const std::string& what) {
    write_bytes(bad, bytes);
    REQUIRE_THROWS_WITH(read_point_cloud(bad), Catch::Contains(bad) && Catch::Contains(what));
  };
  expect_error(npy_bytes("<f4", "(2, 3)", f4, 20), "truncated");
  expect_error(npy_bytes("<i4", "(2, 3)", f4, sizeof f4), "dtype");
  expect_error(npy_bytes("<f4", "(3, 2)", f4, sizeof f4), "shape");
  expect_error(npy_bytes("<f4", "(6,)", f4, sizeof f4), "shape");
  expect_error("NOTNUMPY", "magic");
  const float nan_data[6] = {1, 2, NAN, 4, 5, 6};
  expect_error(npy_bytes("<f4", "(2, 3)", nan_data, sizeof nan_data), "non-finite");
  const std::string badx = tmp_path("bad.xyz");
  write_bytes(badx, "1 2 3\n1 2\n");
  REQUIRE_THROWS_WITH(read_point_cloud(badx), Catch::Contains(badx) && Catch::Contains("line 2"));
  write_bytes(badx, "1 2 nan\n");
  REQUIRE_THROWS_WITH(read_point_cloud(badx), Catch::Contains("non-finite"));
  for (const std::string& p : {p4, p8, px, bad, badx}) std::remove(p.c_str());
}

TEST_CASE("pointcloud: normalisations", "[metrics]") {
  PointCloud pc = {{1, 1, 1}, {3, 2, 1.5f}, {2, 1.5f, 1}};
  PointCloud b = pc, m = pc, s = pc, pm = pc, pp = pc;
  normalize_cloud(b, Normalization::bbox, false);
  normalize_cloud(m, Normalization::max_extent, false);
  normalize_cloud(s, Normalization::unit_sphere, false);
  normalize_cloud(pm, Normalization::paper, true);
  normalize_cloud(pp, Normalization::paper, false);
  // bbox centre (2, 1.5, 1.25), max extent 2 (x).
  REQUIRE(b[0][0] == Approx(-1));
  REQUIRE(b[1][0] == Approx(1));
  REQUIRE(b[1][1] == Approx(0.5));
  REQUIRE(m[1][0] == Approx(0.5));
  REQUIRE(pm[1][0] == Approx(0.5));
  REQUIRE(pp[1][0] == Approx(1));
  double r = 0;
  for (const Vec3f& p : s) r = std::max(r, std::sqrt(double(p[0]) * p[0] + double(p[1]) * p[1] + double(p[2]) * p[2]));
  REQUIRE(r == Approx(1));
  REQUIRE(parse_normalization("paper") == Normalization::paper);
  REQUIRE_THROWS_AS(parse_normalization("global"), std::invalid_argument);
}
