// `genudc eval`: MMD / COV / 1-NNA over CD, EMD and LFD, and JSD, between a generated and a reference
// set (folders of meshes or point clouds). Protocol and conventions: docs/eval.md.
#include <nlohmann/json.hpp>

#include <algorithm>
#include <cstdio>
#include <memory>
#include <sstream>

#include "command.h"
#include "tensor/cpu.h"
#include "tensor/distributed.h"
#include "tensor/fileio.h"
#include "eval/chamfer.h"
#include "tensor/json_text.h"
#include "eval/evaluate.h"
#include "udc/png.h"
#include "udc/render.h"
#include "udc/text.h"

namespace {

struct EvalOptions {
  std::string gen, ref, metrics = "cd,emd,lfd,jsd", norm = "paper", emd = "approx", json;
  int up_axis = 1;
  std::string nearest_png;
  int nearest_count = 16;
  int points = 2048, lfd_px = 256;
  uint64_t seed = 0;
};

using namespace genudc;

// The first `count` generated shapes (top row) above their nearest reference shapes by Chamfer
// distance (bottom row), each labelled with that distance x 1e3: shows whether samples are copies.
void write_nearest_picture(const EvalSet& gen, const EvalSet& ref, int count, const std::string& path) {
  count = std::min<int>(count, int(gen.clouds.size()));
  std::vector<ChamferCloud> g, f;
  for (int i = 0; i < count; ++i) g.push_back(chamfer_prepare(gen.clouds[size_t(i)]));
  for (const PointCloud& c : ref.clouds) f.push_back(chamfer_prepare(c));
  const std::vector<double> d = chamfer_matrix(g, f, false);
  std::vector<TriMesh> meshes(static_cast<size_t>(2 * count));
  std::vector<double> best(static_cast<size_t>(count));
  for (int i = 0; i < count; ++i) {
    const auto row = d.begin() + int64_t(i) * int64_t(f.size());
    const size_t j = size_t(std::min_element(row, row + int64_t(f.size())) - row);
    best[size_t(i)] = d[size_t(i) * f.size() + j];
    if (!gen.from_mesh[size_t(i)] || !ref.from_mesh[j]) throw std::invalid_argument("--nearest needs meshes on both sides");
    meshes[size_t(i)] = gen.meshes[size_t(i)];
    meshes[size_t(count + i)] = ref.meshes[j];
  }
  constexpr int kCell = 160;
  RgbImage img = render_grid_image(meshes, count, 2, kCell);
  const uint8_t ink[3] = {0, 0, 0};
  for (int i = 0; i < count; ++i) {
    char label[32];
    std::snprintf(label, sizeof label, "CD %.2f", best[size_t(i)] * 1e3);
    draw_text(img, i * kCell + 4, kCell + 4, label, ink, 2);
  }
  draw_text(img, 4, 4, "GEN", ink, 2);
  write_png(path, img.width, img.height, 3, img.rgb.data());
  std::printf("wrote %s (generated above, nearest reference below, CD x1e3)\n", path.c_str());
}

void run_eval(const EvalOptions& o) {
  using namespace genudc;
  EvalProtocol p;
  p.points = o.points;
  p.norm = parse_normalization(o.norm);
  p.seed = o.seed;
  p.emd = parse_emd_method(o.emd);
  p.lfd.image_px = o.lfd_px;
  p.up_axis = o.up_axis;
  p.metrics.clear();
  std::stringstream ss(o.metrics);
  for (std::string m; std::getline(ss, m, ',');) {
    if (m != "cd" && m != "emd" && m != "lfd" && m != "jsd" && m != "clean" && m != "upright")
      throw std::invalid_argument("--metrics: unknown metric '" + m + "' (cd, emd, lfd, jsd, clean, upright)");
    p.metrics.insert(m);
  }
  if (p.metrics.empty()) throw std::invalid_argument("--metrics: nothing to compute");
  EvalSet gen, ref;
  std::vector<std::string> empty_gen;
  size_t n_gen_files = 0;
  dist::agree([&] {  // every rank loads both sets (a bad file anywhere stops all); the matrices are split
    std::vector<std::string> gen_files = list_shape_files(o.gen);
    n_gen_files = gen_files.size();
    empty_gen = drop_empty_grids(gen_files);
    if (gen_files.empty()) throw FileError(o.gen, "every generated grid is empty (no flagged edge)");
    gen = load_eval_set("gen", gen_files, p, 1, true);
    ref = load_eval_set("ref", list_shape_files(o.ref), p, 2, true);
  });
  if (p.metrics.count("emd") && p.points > 4096 && p.emd == EmdMethod::exact)
    std::fprintf(stderr, "note: exact EMD is O(n^3) per pair; --points %d will be slow\n", p.points);
  const EvalResult r = evaluate(gen, ref, p, true);
  if (!dist::is_root()) return;  // rank 0 alone reports and writes

  std::printf("genudc eval: %zu generated vs %zu reference shapes, %d points, normalisation %s, EMD %s, seed %llu\n",
              gen.clouds.size(), ref.clouds.size(), p.points, normalization_name(p.norm), emd_method_name(p.emd),
              (unsigned long long)p.seed);
  std::printf("%s", format_table(r, "gen").c_str());
  if (!empty_gen.empty())
    std::printf("%zu of %zu generated grids are empty (no flagged edge), left out of every metric above: %s%s\n",
                empty_gen.size(), n_gen_files, printable(empty_gen.front()).c_str(), empty_gen.size() > 1 ? ", ..." : "");
  if (!o.nearest_png.empty()) write_nearest_picture(gen, ref, o.nearest_count, o.nearest_png);
  if (!o.json.empty()) {
    nlohmann::json j;
    for (const auto& [k, v] : r.values) j[k] = v;
    nlohmann::json proto = {{"points", p.points},
                            {"normalization", normalization_name(p.norm)},
                            {"normalization_rule", p.norm == Normalization::paper
                                                       ? "meshes: bbox centre, max extent 1 ([-0.5, 0.5]); point clouds: bbox centre, max extent 2 ([-1, 1])"
                                                       : "per shape, on the sampled points"},
                            {"emd_method", emd_method_name(p.emd)},
                            {"seed", p.seed},
                            {"n_gen", gen.clouds.size()},
                            {"n_ref", ref.clouds.size()},
                            {"metrics", std::vector<std::string>(p.metrics.begin(), p.metrics.end())},
                            {"sampling", "area-weighted surface sampling, seeded per shape"},
                            {"cd", "squared nearest-neighbour distances, sum of the two directional means"},
                            {"jsd_grid", "28^3 points i/27 - 0.5 within radius 0.5, counts over the set, base 2"},
                            {"nna_tie_rule", "all points at the minimal distance vote equally; at distance 0 the point itself votes too"},
                            {"memorisation",
                             "per distance: nn_gen_median (each generated shape to its nearest reference), nn_ref_median (each "
                             "reference to its nearest other one), novelty = their ratio (~1 for fresh draws, ~0 for copies), "
                             "copy_share = generated shapes nearer than copy_threshold, the 10th percentile of the references' own"},
                            {"threads", num_threads()}};
    if (p.emd == EmdMethod::auction) {
      const AuctionOptions a;
      proto["emd_auction_eps_final_rel"] = a.eps_final_rel;
      proto["emd_auction_eps_factor"] = a.eps_factor;
      proto["emd_auction_coarse_ratio"] = a.coarse_ratio;
      proto["emd_auction_coarse_eps_rel"] = a.coarse_eps_rel;
      proto["emd_auction_bound"] = "auction EMD - exact EMD <= eps_final_rel * diagonal of the pair's joint bounding box";
    }
    if (p.metrics.count("lfd")) proto["lfd_image_px"] = p.lfd.image_px;
    if (p.metrics.count("clean"))
      proto["clean"] = "per generated mesh: share of its area in pieces (vertex-connected) below 5 % of its largest piece";
    if (p.metrics.count("upright")) {
      proto["up_axis"] = p.up_axis;
      proto["upright"] = "the best of 24 axis rotations (Chamfer, 512-point subsample, to the nearest reference) keeps +up";
    }
    j["protocol"] = proto;
    j["gen_files"] = gen.paths;
    j["gen_empty_files"] = empty_gen;  // left out of every metric
    j["ref_files"] = ref.paths;
    j["seconds"] = r.seconds;
    write_file_atomic(o.json, json_text(j, 2) + "\n");
    std::printf("wrote %s\n", o.json.c_str());
  }
}

genudc::CommandRegistrar reg("eval", "Evaluate a generated set against a reference set (MMD/COV/1-NNA over CD, EMD, LFD; JSD)",
                             [](CLI::App& cmd) {
                               auto o = std::make_shared<EvalOptions>();
                               cmd.add_option("--gen", o->gen, "Folder of generated meshes or point clouds")->required();
                               cmd.add_option("--ref", o->ref, "Folder of reference meshes or point clouds")->required();
                               cmd.add_option("--points", o->points, "Points per shape (default 2048)")
                                   ->check(CLI::Range(16, 1 << 20));
                               cmd.add_option("--metrics", o->metrics, "Comma list of cd, emd, lfd, jsd, clean, upright (default cd,emd,lfd,jsd)");
                               cmd.add_option("--up-axis", o->up_axis, "Up axis of the data for upright (0 x, 1 y, 2 z)")
                                   ->check(CLI::Range(0, 2))
                                   ->capture_default_str();
                               cmd.add_option("--norm", o->norm, "none | bbox | max_extent | unit_sphere | paper (default)");
                               cmd.add_option("--seed", o->seed, "Sampling seed (default 0)");
                               cmd.add_option("--emd", o->emd, "approx (auction, default) | exact (Hungarian)");
                               cmd.add_option("--lfd-px", o->lfd_px, "LFD silhouette resolution (default 256)")
                                   ->check(CLI::Range(16, 2048));
                               cmd.add_option("--json", o->json, "Write every value (unscaled) and the protocol here");
                               cmd.add_option("--nearest", o->nearest_png,
                                              "Write a PNG: the first generated shapes above their nearest references (CD)");
                               cmd.add_option("--nearest-count", o->nearest_count, "Shapes in the --nearest picture")
                                   ->check(CLI::Range(1, 64))
                                   ->capture_default_str();
                               genudc::add_threads_option(cmd);
                               cmd.callback([o] { run_eval(*o); });
                             });

}  // namespace
