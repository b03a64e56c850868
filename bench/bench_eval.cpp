// `genudc bench eval`: the evaluator's speed on the issue's workload (100 generated x 100 reference
// shapes, 2048 points: all three matrices of CD, EMD and LFD, and JSD), plus per-pair kernel timings
// (median of repeats) and the auction EMD's measured error against the exact one.
#include <nlohmann/json.hpp>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <memory>

#include "tensor/cpu.h"
#include "tensor/fileio.h"
#include "tensor/json_text.h"
#include "tensor/rng.h"
#include "bench/timing.h"
#include "cli/command.h"
#include "udc/mesh_io.h"
#include "eval/chamfer.h"
#include "eval/emd.h"
#include "eval/evaluate.h"

namespace {

using namespace genudc;
using Clock = std::chrono::steady_clock;

double since(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }

template <class F>
double median_seconds(int repeats, F&& f) {  // no warm-up: an exact EMD pair takes seconds
  return bench::median_timing(repeats, bench::CpuClock::thread, f, false).wall_ms * 1e-3;
}

// The bundled meshes (or, without them, procedural tori), each randomly rotated and stretched so that
// no two shapes of a set are the same.
std::vector<TriMesh> make_shapes(const std::string& dir, int n, uint64_t seed) {
  std::vector<TriMesh> base;
  std::error_code ec;
  if (std::filesystem::is_directory(dir, ec))
    for (const std::string& p : list_shape_files(dir))
      if (is_mesh_file(p)) base.push_back(read_mesh(p));
  if (base.empty()) {
    for (int k = 0; k < 8; ++k) {  // tori of different thickness
      TriMesh t;
      const int nu = 48, nv = 24;
      const double R = 1, r = 0.1 + 0.08 * k;
      for (int i = 0; i < nu; ++i)
        for (int j = 0; j < nv; ++j) {
          const double u = 2 * M_PI * i / nu, v = 2 * M_PI * j / nv;
          t.vertices.push_back({(R + r * std::cos(v)) * std::cos(u), r * std::sin(v), (R + r * std::cos(v)) * std::sin(u)});
        }
      for (int i = 0; i < nu; ++i)
        for (int j = 0; j < nv; ++j) {
          const int a = i * nv + j, b = ((i + 1) % nu) * nv + j, c = ((i + 1) % nu) * nv + (j + 1) % nv, d = i * nv + (j + 1) % nv;
          t.faces.push_back({a, b, c});
          t.faces.push_back({a, c, d});
        }
      t.source = "torus" + std::to_string(k);
      base.push_back(t);
    }
  }
  Rng rng(seed);
  std::vector<TriMesh> out;
  for (int i = 0; i < n; ++i) {
    TriMesh m = base[(i * 7 + int(seed)) % base.size()];
    const std::array<double, 9> r = random_rotation(rng);
    const double s[3] = {rng.uniform(0.8f, 1.25f), rng.uniform(0.8f, 1.25f), rng.uniform(0.8f, 1.25f)};
    for (Vec3d& v : m.vertices) {
      const Vec3d p = v;
      for (int k = 0; k < 3; ++k) v[k] = s[k] * (r[3 * k] * p[0] + r[3 * k + 1] * p[1] + r[3 * k + 2] * p[2]);
    }
    m.source += "#" + std::to_string(i);
    out.push_back(std::move(m));
  }
  return out;
}

struct BenchOptions {
  int n = 100, points = 2048, repeats = 5, exact_pairs = 3;
  std::string metrics = "cd,emd,lfd,jsd", meshes = "../shared/data/meshes", json;
};

void run(const BenchOptions& o) {
  EvalProtocol p;
  p.points = o.points;
  const auto t_load = Clock::now();
  const EvalSet gen = make_eval_set("gen", make_shapes(o.meshes, o.n, 1), p, 1);
  const EvalSet ref = make_eval_set("ref", make_shapes(o.meshes, o.n, 2), p, 2);
  std::printf("bench eval: %d x %d shapes, %d points, normalisation paper, %d threads, isa %s (sampling %.2f s)\n", o.n, o.n,
              o.points, num_threads(), isa_name(best_isa()), since(t_load));
  nlohmann::json j = {{"n", o.n}, {"points", o.points}, {"threads", num_threads()}, {"isa", isa_name(best_isa())}};

  // Per pair, one thread: fast Chamfer vs the double reference; auction vs exact EMD.
  const ChamferCloud ca = chamfer_prepare(gen.clouds[0]), cb = chamfer_prepare(ref.clouds[0]);
  const double cd_fast = median_seconds(o.repeats, [&] {
    for (int k = 0; k < 20; ++k) chamfer(ca, cb);
  }) / 20;
  const double cd_ref = median_seconds(1, [&] { chamfer_reference(gen.clouds[0], ref.clouds[0]); });
  const double pair_flop = 8.0 * o.points * o.points;  // 3 sub + 3 mul/fma + 2 min per point pair
  std::printf("CD  pair: %.3f ms fast (%.1f GFLOP/s at 8 flop/point pair), %.1f ms double reference: %.0fx\n", cd_fast * 1e3,
              pair_flop / cd_fast * 1e-9, cd_ref * 1e3, cd_ref / cd_fast);
  j["cd_pair_ms"] = cd_fast * 1e3;
  j["cd_pair_reference_ms"] = cd_ref * 1e3;
  j["cd_pair_gflops"] = pair_flop / cd_fast * 1e-9;

  if (o.metrics.find("emd") != std::string::npos) {
    double worst = 0, mean = 0, t_exact = 0, t_auction = 0, bids = 0;
    for (int k = 0; k < o.exact_pairs; ++k) {
      const PointCloud &a = gen.clouds[k], &b = ref.clouds[k];
      double ex = 0, ap = 0;
      AuctionStats st;
      t_exact += median_seconds(1, [&] { ex = emd_exact(a, b); });
      t_auction += median_seconds(o.repeats, [&] { ap = emd_auction(a, b, {}, &st); });
      bids += double(st.bids) / o.points;
      const double rel = (ap - ex) / ex;
      worst = std::max(worst, rel);
      mean += rel / o.exact_pairs;
      std::printf("EMD pair %d: exact %.6f  auction %.6f  relative error %.2e (bound %.2e)\n", k, ex, ap, rel, st.eps_final / ex);
    }
    std::printf("EMD pair: %.1f ms auction (%.1f bids/point), %.1f ms exact Hungarian; auction error mean %.2e, worst %.2e\n",
                t_auction / o.exact_pairs * 1e3, bids / o.exact_pairs, t_exact / o.exact_pairs * 1e3, mean, worst);
    j["emd_pair_auction_ms"] = t_auction / o.exact_pairs * 1e3;
    j["emd_pair_exact_ms"] = t_exact / o.exact_pairs * 1e3;
    j["emd_auction_rel_error_mean"] = mean;
    j["emd_auction_rel_error_worst"] = worst;
  }

  // The full workload: three matrices per distance, as `genudc eval` computes them.
  std::stringstream ss(o.metrics);
  for (std::string m; std::getline(ss, m, ',');) {
    EvalProtocol q = p;
    q.metrics = {m};
    const auto t0 = Clock::now();
    const EvalResult r = evaluate(gen, ref, q, true);
    const double s = since(t0);
    std::printf("%-4s all matrices + metrics: %.2f s", m.c_str(), s);
    for (const auto& [k, v] : r.values) std::printf("  %s=%.6g", k.c_str(), v);
    if (r.seconds.count("lfd_render")) std::printf("  (rendering + features %.2f s)", r.seconds.at("lfd_render"));
    std::printf("\n");
    j[m + "_total_s"] = s;
    if (r.seconds.count("lfd_render")) j["lfd_render_s"] = r.seconds.at("lfd_render");
  }
  if (!o.json.empty()) write_file_atomic(o.json, json_text(j, 2) + "\n");
}

genudc::CommandRegistrar reg("bench", "eval", "Evaluator timings: 100 x 100 shapes, 2048 points, CD/EMD/LFD/JSD",
                             [](CLI::App& cmd) {
                               auto o = std::make_shared<BenchOptions>();
                               cmd.add_option("--n", o->n, "Shapes per set (default 100)")->check(CLI::Range(2, 100000));
                               cmd.add_option("--points", o->points, "Points per shape (default 2048)")->check(CLI::Range(16, 1 << 20));
                               cmd.add_option("--metrics", o->metrics, "Comma list of cd, emd, lfd, jsd (default all)");
                               cmd.add_option("--meshes", o->meshes, "Folder of meshes to build the sets from (default ../shared/data/meshes; tori if missing)");
                               cmd.add_option("--repeats", o->repeats, "Repeats of the per-pair timings (median)")->check(CLI::Range(1, 1000));
                               cmd.add_option("--exact-pairs", o->exact_pairs, "Pairs on which exact EMD is timed and compared")->check(CLI::Range(1, 100));
                               cmd.add_option("--json", o->json, "Write the figures here");
                               genudc::add_threads_option(cmd);
                               cmd.callback([o] { run(*o); });
                             });

}  // namespace
