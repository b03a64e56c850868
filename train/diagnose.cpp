#include "diagnose.h"

#include <algorithm>
#include <cmath>

#include "tensor/autograd.h"
#include "tensor/progress.h"
#include "train/generate.h"
#include "udc/extract.h"
#include "udc/surface_distance.h"

namespace genudc {

namespace {

constexpr int kChunk = 4;  // shapes per network evaluation

std::vector<BatchSampler::Pick> picks_of(size_t first, size_t count) {
  std::vector<BatchSampler::Pick> p;
  for (size_t i = first; i < first + count; ++i) p.push_back({int(i), 0});
  return p;
}

UdcGrid grid_of(const UdcGrid& s, const std::vector<float>& V) {
  UdcGrid g = s;
  g.V = V;
  return g;
}

// Area-weighted mean |cos| between corresponding faces of two meshes with the same faces.
double face_normal_consistency(const TriMesh& a, const TriMesh& b) {
  double num = 0, den = 0;
  auto normal = [](const TriMesh& m, const Tri& t) {
    const Vec3d& p = m.vertices[size_t(t[0])];
    const Vec3d& q = m.vertices[size_t(t[1])];
    const Vec3d& r = m.vertices[size_t(t[2])];
    const Vec3d u{q[0] - p[0], q[1] - p[1], q[2] - p[2]}, v{r[0] - p[0], r[1] - p[1], r[2] - p[2]};
    return Vec3d{u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0]};
  };
  for (size_t f = 0; f < a.faces.size(); ++f) {
    const Vec3d na = normal(a, a.faces[f]), nb = normal(b, b.faces[f]);
    const double la = std::sqrt(na[0] * na[0] + na[1] * na[1] + na[2] * na[2]);
    const double lb = std::sqrt(nb[0] * nb[0] + nb[1] * nb[1] + nb[2] * nb[2]);
    if (la <= 0 || lb <= 0) continue;
    num += std::fabs(na[0] * nb[0] + na[1] * nb[1] + na[2] * nb[2]) / lb;  // |cos| x (2 x area of a)
    den += la;
  }
  return den > 0 ? num / den : 1.0;
}

}  // namespace

Quantiles Quantiles::of(std::vector<double> v) {
  Quantiles q;
  if (v.empty()) return q;
  std::sort(v.begin(), v.end());
  auto at = [&](double f) { return v[size_t(std::lround(f * double(v.size() - 1)))]; };
  double s = 0;
  for (double x : v) s += x;
  q.mean = s / double(v.size());
  q.median = at(0.5);
  q.p10 = at(0.1);
  q.p90 = at(0.9);
  return q;
}

VaeDiagnosis diagnose_vae(const Pipeline& p, const std::vector<UdcGrid>& shapes, bool progress) {
  if (p.cfg.model.joint_fv) throw std::invalid_argument("diagnose: the joint_fv ablation's VAE is not diagnosed yet");
  NoGradGuard no_grad;
  VaeDiagnosis d;
  std::vector<double> ious;
  for (float t = -0.8f; t < 0.85f; t += 0.1f) d.thresholds.push_back(std::round(t * 10) / 10);
  std::vector<int64_t> sweep_tp(d.thresholds.size()), sweep_union(d.thresholds.size());
  Progress bar("diagnose vae", int64_t(shapes.size()), progress);
  for (size_t b = 0; b < shapes.size(); b += kChunk) {
    const size_t count = std::min<size_t>(kChunk, shapes.size() - b);
    Tensor dec = p.vae->decode(p.vae->encode_latent(batch_f(shapes, picks_of(b, count)))).contiguous();
    for (size_t s = 0; s < count; ++s) {
      const UdcGrid& gt = shapes[b + s];
      const float* f_hat = dec.data() + int64_t(s) * dec.numel() / int64_t(count);
      const std::vector<uint8_t> F = threshold_faces(f_hat, gt.X, p.cfg.sample.f_threshold);
      for (size_t k = 0; k < d.thresholds.size(); ++k) {
        const std::vector<uint8_t> Fk = threshold_faces(f_hat, gt.X, d.thresholds[k]);
        for (size_t e = 0; e < Fk.size(); ++e) {
          sweep_tp[k] += Fk[e] && gt.F[e];
          sweep_union[k] += Fk[e] || gt.F[e];
        }
      }
      int64_t tp = 0, fp = 0, fn = 0;
      for (size_t e = 0; e < F.size(); ++e) {
        tp += F[e] && gt.F[e];
        fp += F[e] && !gt.F[e];
        fn += !F[e] && gt.F[e];
      }
      d.true_pos += tp;
      d.false_pos += fp;
      d.false_neg += fn;
      ious.push_back(tp + fp + fn ? double(tp) / double(tp + fp + fn) : 1.0);
    }
    bar.tick(int64_t(count));
  }
  bar.finish();
  d.shapes = int64_t(shapes.size());
  d.precision = d.true_pos + d.false_pos ? double(d.true_pos) / double(d.true_pos + d.false_pos) : 1.0;
  d.recall = d.true_pos + d.false_neg ? double(d.true_pos) / double(d.true_pos + d.false_neg) : 1.0;
  const int64_t uni = d.true_pos + d.false_pos + d.false_neg;
  d.iou = uni ? double(d.true_pos) / double(uni) : 1.0;
  d.iou_per_shape = Quantiles::of(ious);
  for (size_t k = 0; k < d.thresholds.size(); ++k)
    d.iou_at.push_back(sweep_union[k] ? double(sweep_tp[k]) / double(sweep_union[k]) : 1.0);
  return d;
}

std::vector<UdcGrid> reconstruct(const Pipeline& p, const std::vector<UdcGrid>& shapes, bool progress) {
  NoGradGuard no_grad;
  std::vector<UdcGrid> out;
  Progress bar("reconstruct", int64_t(shapes.size()), progress);
  for (size_t b = 0; b < shapes.size(); b += kChunk) {
    const size_t count = std::min<size_t>(kChunk, shapes.size() - b);
    const Tensor mu = p.vae->encode_latent(batch_f(shapes, picks_of(b, count))).contiguous();
    std::vector<UdcGrid> rec = decode_latents(p, mu, "recon_", int(b));
    for (size_t s = 0; s < count; ++s) {
      rec[s].name = shapes[b + s].name;
      out.push_back(std::move(rec[s]));
    }
    bar.tick(int64_t(count));
  }
  bar.finish();
  return out;
}

RefinerDiagnosis diagnose_refiner(const Pipeline& p, const std::vector<UdcGrid>& shapes, bool progress) {
  if (!p.refiner) throw std::invalid_argument("diagnose: this pipeline has no refiner (joint_fv)");
  NoGradGuard no_grad;
  RefinerDiagnosis d;
  std::vector<double> verr, cd, nc;
  Progress bar("diagnose refiner", int64_t(shapes.size()), progress);
  for (size_t b = 0; b < shapes.size(); b += kChunk) {
    const size_t count = std::min<size_t>(kChunk, shapes.size() - b);
    Tensor out = p.refiner->forward(batch_f(shapes, picks_of(b, count))).contiguous();
    for (size_t s = 0; s < count; ++s) {
      const UdcGrid& gt = shapes[b + s];
      const int64_t n3 = int64_t(gt.X) * gt.X * gt.X;
      const std::vector<float> V = vertices_from_output(out.data() + int64_t(s) * 3 * n3, gt.F, gt.X);
      ExtractOptions eo;
      eo.grid_units = true;
      const TriMesh mg = extract_mesh(grid_of(gt, gt.V), eo), mp = extract_mesh(grid_of(gt, V), eo);
      // Vertex error over the cubes the extraction uses: mesh vertices in the same (i, j, k) order.
      for (size_t v = 0; v < mg.vertices.size(); ++v) {
        double e2 = 0;
        for (int a = 0; a < 3; ++a) e2 += (mg.vertices[v][size_t(a)] - mp.vertices[v][size_t(a)]) * (mg.vertices[v][size_t(a)] - mp.vertices[v][size_t(a)]);
        verr.push_back(std::sqrt(e2));
      }
      if (!mg.faces.empty()) {
        cd.push_back(chamfer_point_to_surface(mg, mp, 4096, 1).l1());
        nc.push_back(face_normal_consistency(mg, mp));
      }
    }
    bar.tick(int64_t(count));
  }
  bar.finish();
  d.shapes = int64_t(shapes.size());
  d.vertices = int64_t(verr.size());
  d.vertex_error = Quantiles::of(verr);
  d.chamfer_l1 = Quantiles::of(cd);
  d.normal_consistency = Quantiles::of(nc);
  return d;
}

LatentDiagnosis diagnose_latents(const Pipeline& p, const std::vector<UdcGrid>& shapes, int n, uint64_t seed, bool progress) {
  NoGradGuard no_grad;
  LatentDiagnosis d;
  const Shape ls = p.cfg.model.latent_shape();
  const int64_t C = ls[0], per = ls.numel() / C;
  auto stats = [&](const Tensor& z, std::vector<double>& mean, std::vector<double>& sd) {
    const int64_t N = z.size(0);
    mean.assign(size_t(C), 0.0);
    sd.assign(size_t(C), 0.0);
    for (int64_t c = 0; c < C; ++c) {
      double s = 0, s2 = 0;
      for (int64_t i = 0; i < N; ++i)
        for (int64_t k = 0; k < per; ++k) {
          const double v = z.data()[(i * C + c) * per + k];
          s += v;
          s2 += v * v;
        }
      const double cnt = double(N * per);
      mean[size_t(c)] = s / cnt;
      sd[size_t(c)] = std::sqrt(std::max(0.0, s2 / cnt - mean[size_t(c)] * mean[size_t(c)]));
    }
  };
  std::vector<int64_t> dims = ls.vec();
  dims.insert(dims.begin(), int64_t(shapes.size()));
  Tensor all = Tensor::empty(Shape(dims));
  for (size_t b = 0; b < shapes.size(); b += kChunk) {
    const size_t count = std::min<size_t>(kChunk, shapes.size() - b);
    Tensor mu = p.vae->encode_latent(batch_f(shapes, picks_of(b, count))).contiguous();
    std::copy(mu.data(), mu.data() + mu.numel(), all.data() + int64_t(b) * C * per);
  }
  p.stats.normalize(all);
  stats(all, d.data_mean, d.data_std);
  GenerateOptions go;
  go.n = n;
  go.seed = seed;
  go.progress = progress;
  Tensor z;
  generate(p, go, &z);
  stats(z, d.sample_mean, d.sample_std);
  d.samples = n;
  d.data = int(shapes.size());
  return d;
}

}  // namespace genudc
