// `genudc diagnose (--model DIR | --run DIR) --data UDC_DIR [--stages vae,refiner,diffusion]
// [--samples N] [--seed S] [--json OUT]`: each stage measured on shapes it was not trained on
// (train/diagnose.h), printed as a table and written as JSON.
#include <cstdio>
#include <filesystem>
#include <memory>
#include <nlohmann/json.hpp>
#include <sstream>

#include "command.h"
#include "tensor/fileio.h"
#include "tensor/json_text.h"
#include "train/diagnose.h"
#include "train/generate.h"
#include "udc/components.h"
#include "udc/extract.h"
#include "udc/mesh_io.h"

namespace {

using nlohmann::json;

struct DiagnoseOptions {
  std::string run, model, data, json_out, recon_out;
  std::string stages = "vae,refiner,diffusion";
  int samples = 32;
  uint64_t seed = 1;
};

json quantiles(const genudc::Quantiles& q) { return {{"mean", q.mean}, {"median", q.median}, {"p10", q.p10}, {"p90", q.p90}}; }

void run_diagnose(const DiagnoseOptions& o) {
  if (o.run.empty() == o.model.empty()) throw std::invalid_argument("give exactly one of --model and --run");
  const std::string dir = o.model.empty() ? o.run : o.model;
  const bool want_vae = o.stages.find("vae") != std::string::npos;
  const bool want_ref = o.stages.find("refiner") != std::string::npos;
  const bool want_diff = o.stages.find("diffusion") != std::string::npos;
  const genudc::Pipeline p = genudc::load_pipeline(dir, want_diff);
  const std::vector<genudc::UdcGrid> shapes = genudc::load_udc_folder(o.data);
  if (shapes.front().X != p.cfg.model.resolution)
    throw genudc::FileError(o.data, "grids are " + std::to_string(shapes.front().X) + "^3, the model wants " +
                                        std::to_string(p.cfg.model.resolution) + "^3");
  json j = {{"model", dir}, {"data", o.data}, {"shapes", shapes.size()}};
  if (want_vae) {
    const genudc::VaeDiagnosis d = genudc::diagnose_vae(p, shapes, true);
    std::printf("vae      F reconstruction  precision %.4f  recall %.4f  IoU %.4f  (per shape IoU median %.4f, p10 %.4f)\n",
                d.precision, d.recall, d.iou, d.iou_per_shape.median, d.iou_per_shape.p10);
    std::printf("vae      IoU by f_threshold:");
    json sweep = json::array();
    for (size_t k = 0; k < d.thresholds.size(); ++k) {
      std::printf(" %.1f:%.3f", double(d.thresholds[k]), d.iou_at[k]);
      sweep.push_back({{"f_threshold", d.thresholds[k]}, {"iou", d.iou_at[k]}});
    }
    std::printf("\n");
    j["vae"] = {{"f_threshold", p.cfg.sample.f_threshold}, {"threshold_sweep", sweep},
                {"precision", d.precision}, {"recall", d.recall}, {"iou", d.iou},
                {"true_pos", d.true_pos}, {"false_pos", d.false_pos}, {"false_neg", d.false_neg},
                {"iou_per_shape", quantiles(d.iou_per_shape)}};
  }
  if (want_ref && p.refiner) {
    const genudc::RefinerDiagnosis d = genudc::diagnose_refiner(p, shapes, true);
    std::printf("refiner  V from true F     vertex error median %.4f cells (p90 %.4f)  Chamfer-L1 median %.4f cells  NC median %.4f (p10 %.4f)\n",
                d.vertex_error.median, d.vertex_error.p90, d.chamfer_l1.median, d.normal_consistency.median,
                d.normal_consistency.p10);
    j["refiner"] = {{"vertices", d.vertices}, {"vertex_error_cells", quantiles(d.vertex_error)},
                    {"chamfer_l1_cells", quantiles(d.chamfer_l1)}, {"normal_consistency", quantiles(d.normal_consistency)}};
  }
  if (want_diff) {
    const genudc::LatentDiagnosis d = genudc::diagnose_latents(p, shapes, o.samples, o.seed, true);
    std::ostringstream line;
    json ch = json::array();
    for (size_t c = 0; c < d.data_mean.size(); ++c) {
      char buf[96];
      std::snprintf(buf, sizeof buf, " c%zu %.3f/%.3f vs %.3f/%.3f", c, d.data_mean[c], d.data_std[c], d.sample_mean[c], d.sample_std[c]);
      line << buf;
      ch.push_back({{"data_mean", d.data_mean[c]}, {"data_std", d.data_std[c]}, {"sample_mean", d.sample_mean[c]}, {"sample_std", d.sample_std[c]}});
    }
    std::printf("latents  mean/std data vs %d samples:%s\n", d.samples, line.str().c_str());
    j["latents"] = {{"samples", d.samples}, {"seed", o.seed}, {"channels", ch}};
  }
  if (!o.recon_out.empty()) {
    std::filesystem::create_directories(o.recon_out);
    int64_t removed = 0;
    for (const genudc::UdcGrid& s : genudc::reconstruct(p, shapes, true)) {
      genudc::UdcGrid g = s;
      removed += genudc::remove_small_components(g, 0.05);
      genudc::ExtractOptions eo;
      eo.orient = true;
      eo.grid_units = true;
      const genudc::TriMesh m = genudc::extract_mesh(g, eo);
      if (!m.faces.empty()) genudc::write_mesh((std::filesystem::path(o.recon_out) / (s.name + ".obj")).string(), m);
    }
    std::printf("wrote the VAE + refiner reconstructions to %s (as genudc sample cleans them)\n", o.recon_out.c_str());
  }
  if (!o.json_out.empty()) genudc::write_file_atomic(o.json_out, genudc::json_text(j, 2) + "\n");
}

genudc::CommandRegistrar reg("diagnose", "Measure each stage of a trained pipeline on held-out .udc grids",
                             [](CLI::App& cmd) {
                               auto o = std::make_shared<DiagnoseOptions>();
                               cmd.add_option("--model", o->model, "Model folder (models/NAME)");
                               cmd.add_option("--run", o->run, "Run folder (genudc train --out)");
                               cmd.add_option("--data", o->data, "Folder of held-out .udc grids")->required();
                               cmd.add_option("--stages", o->stages, "Comma list of vae, refiner, diffusion")->capture_default_str();
                               cmd.add_option("--samples", o->samples, "Latents to sample for the diffusion statistics")
                                   ->check(CLI::PositiveNumber)->capture_default_str();
                               cmd.add_option("--seed", o->seed, "Seed of the sampled latents");
                               cmd.add_option("--json", o->json_out, "Write the figures as JSON");
                               cmd.add_option("--write-recon", o->recon_out,
                                              "Write each shape through VAE + refiner as OBJ here (a perfect "
                                              "diffusion's samples; evaluate them like samples)");
                               genudc::add_threads_option(cmd);
                               cmd.callback([o] { run_diagnose(*o); });
                             });

}  // namespace
