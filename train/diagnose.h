// Stage-by-stage diagnosis of a trained pipeline on shapes it was not trained on, so that a bad
// sample can be blamed on the stage that made it (`genudc diagnose`, docs/results.md):
//
//   VAE       F -> mu -> decode -> threshold: precision, recall and IoU of the flagged inner edges
//             (pooled over all shapes, and the per-shape IoU's median and 10th percentile), and the
//             pooled IoU over a sweep of thresholds (to choose sample.f_threshold on training data);
//   refiner   ground-truth F -> V: the vertex error in cells (Euclidean, over the cubes that carry a
//             vertex), the Chamfer-L1 distance (cells, point-to-surface, both ways) and the normal
//             consistency (area-weighted mean |cos| of corresponding faces: both meshes have F's faces)
//             between the extracted mesh and the ground-truth UDC mesh;
//   diffusion per-channel mean and standard deviation of sampled latents against the encoded data,
//             both in the diffusion's normalised space.
#pragma once
#include <cstdint>
#include <vector>

#include "train/dataset.h"
#include "train/pipeline.h"

namespace genudc {

struct Quantiles {
  double mean = 0, median = 0, p10 = 0, p90 = 0;
  static Quantiles of(std::vector<double> v);
};

struct VaeDiagnosis {
  int64_t shapes = 0, true_pos = 0, false_pos = 0, false_neg = 0;  // at the config's f_threshold
  double precision = 0, recall = 0, iou = 0;  // pooled
  Quantiles iou_per_shape;
  std::vector<float> thresholds;    // a sweep of f_threshold ...
  std::vector<double> iou_at;       // ... and the pooled IoU at each
};

struct RefinerDiagnosis {
  int64_t shapes = 0, vertices = 0;
  Quantiles vertex_error;      // cells, per vertex
  Quantiles chamfer_l1;        // cells, per shape
  Quantiles normal_consistency;  // per shape
};

struct LatentDiagnosis {
  int samples = 0, data = 0;
  std::vector<double> data_mean, data_std, sample_mean, sample_std;  // per channel
};

VaeDiagnosis diagnose_vae(const Pipeline& p, const std::vector<UdcGrid>& shapes, bool progress);
// The shapes through the VAE (mu) and the refiner, as `genudc sample` would make them from their
// latents: with a perfect diffusion model, samples could be no closer to the data than these.
std::vector<UdcGrid> reconstruct(const Pipeline& p, const std::vector<UdcGrid>& shapes, bool progress);
RefinerDiagnosis diagnose_refiner(const Pipeline& p, const std::vector<UdcGrid>& shapes, bool progress);
// Encodes `shapes` and samples `n` latents (the config's sampler, seeded).
LatentDiagnosis diagnose_latents(const Pipeline& p, const std::vector<UdcGrid>& shapes, int n, uint64_t seed, bool progress);

}  // namespace genudc
