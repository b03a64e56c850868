#include "generate.h"

#include <algorithm>
#include <filesystem>
#include <stdexcept>

#include "tensor/autograd.h"
#include "tensor/fileio.h"
#include "tensor/ops.h"
#include "tensor/progress.h"
#include "train/ddpm.h"
#include "train/run_config.h"

namespace genudc {

namespace fs = std::filesystem;

std::vector<UdcGrid> decode_latents(const Pipeline& p, const Tensor& z, const std::string& prefix, int first) {
  NoGradGuard no_grad;
  const int X = p.cfg.model.resolution, count = int(z.size(0));
  const int64_t per = 3 * int64_t(X) * X * X;
  Tensor dec = p.vae->decode(z).contiguous();  // (count, 3 or 6, X, X, X)
  std::vector<std::vector<uint8_t>> faces;
  for (int s = 0; s < count; ++s) faces.push_back(threshold_faces(dec.data() + s * dec.numel() / count, X, p.cfg.sample.f_threshold));
  Tensor vout;
  if (p.refiner) {
    Tensor fin = Tensor::empty({count, 3, X, X, X});
    for (int s = 0; s < count; ++s)
      for (int64_t i = 0; i < per; ++i) fin.data()[s * per + i] = faces[size_t(s)][size_t(i)] ? 1.0f : -1.0f;
    vout = p.refiner->forward(fin).contiguous();
  }
  std::vector<UdcGrid> out;
  for (int s = 0; s < count; ++s) {
    const float* v = p.refiner ? vout.data() + s * per : dec.data() + s * 2 * per + per;  // joint: channels 3..5
    char name[64];
    std::snprintf(name, sizeof name, "%s%04d", prefix.c_str(), first + s);
    UdcGrid g;
    g.X = X;
    g.F = faces[size_t(s)];
    g.V = vertices_from_output(v, g.F, X);
    g.name = name;
    out.push_back(std::move(g));
  }
  return out;
}

std::vector<UdcGrid> generate(const GenerateOptions& opt, Tensor* latents, std::vector<Trajectory>* trajectories) {
  return generate(load_pipeline(opt.dir), opt, latents, trajectories);
}

std::vector<UdcGrid> generate(const Pipeline& p, const GenerateOptions& opt, Tensor* latents,
                                 std::vector<Trajectory>* trajectories) {
  const RunConfig& cfg = p.cfg;
  const std::string sampler = opt.sampler.empty() ? cfg.sample.sampler : opt.sampler;
  const int steps = opt.steps > 0 ? opt.steps : cfg.sample.steps;
  if (sampler != "ddpm" && sampler != "ddim") throw std::invalid_argument("--sampler must be ddpm or ddim");
  if (opt.n < 1 || opt.batch < 1) throw std::invalid_argument("--n and the batch must be >= 1");
  if (opt.eta > 1) throw std::invalid_argument("--eta must be in [0, 1]");
  if (!p.eps_net) throw FileError(p.dir, "has no diffusion stage");
  NoGradGuard no_grad;
  const DdpmSchedule schedule = DdpmSchedule::linear(cfg.ddpm.timesteps, cfg.ddpm.beta_start, cfg.ddpm.beta_end);
  EpsModel model = [&](const Tensor& x, const std::vector<int>& t) {
    std::vector<float> tv(t.begin(), t.end());
    return p.eps_net->forward(x, Tensor::from_vector({int64_t(t.size())}, tv));
  };
  const int64_t evals_per_batch = sampler == "ddpm" ? schedule.T : steps;
  const int batches = (opt.n + opt.batch - 1) / opt.batch;
  const int first = std::max(0, opt.first_batch), last = opt.last_batch < 0 ? batches : std::min(batches, opt.last_batch);
  Progress bar("sample " + sampler, evals_per_batch * std::max(0, last - first), opt.progress);
  SamplerOptions so;
  so.clip_x0 = cfg.sample.clip_x0;
  so.clip_bound = p.stats.bound;
  so.eta = opt.eta >= 0 ? opt.eta : cfg.sample.eta;
  so.progress = &bar;
  std::vector<UdcGrid> out;
  const Shape shape = cfg.model.latent_shape();
  if (latents) {
    std::vector<int64_t> all = shape.vec();
    all.insert(all.begin(), opt.n);
    *latents = Tensor::empty(Shape(all));
  }
  for (int b = first; b < last; ++b) {
    const int count = std::min(opt.batch, opt.n - b * opt.batch);
    std::vector<int64_t> dims = shape.vec();
    dims.insert(dims.begin(), count);
    Rng rng(opt.seed * 0x9e3779b97f4a7c15ULL + uint64_t(b));
    // Trajectory: the x0 estimates at `frames` evenly spaced network evaluations, the last one included.
    std::vector<std::pair<int, Tensor>> x0s;
    const int frames = trajectories ? opt.trajectory_frames : 0;
    int64_t eval_index = 0;
    if (frames > 0)
      so.on_x0 = [&](int t, const Tensor& x0) {
        const int64_t k = eval_index++;
        for (int f = 0; f < frames; ++f)
          if (k == (evals_per_batch - 1) * (f + 1) / frames) x0s.push_back({t, x0.clone()});
      };
    Tensor z = sampler == "ddpm" ? sample_ddpm(schedule, model, Shape(dims), rng, so)
                                 : sample_ddim(schedule, model, Shape(dims), steps, rng, so);
    z = z.contiguous();
    if (latents) std::copy(z.data(), z.data() + z.numel(), latents->data() + int64_t(b) * opt.batch * shape.numel());
    p.stats.denormalize(z);
    for (UdcGrid& s : decode_latents(p, z, "sample_", b * opt.batch)) out.push_back(std::move(s));
    if (frames > 0) {
      const size_t first = trajectories->size();
      trajectories->resize(first + size_t(count));
      for (auto& [t, x0] : x0s) {
        p.stats.denormalize(x0);
        std::vector<UdcGrid> shapes = decode_latents(p, x0, "frame_", 0);
        for (int s = 0; s < count; ++s) {
          (*trajectories)[first + size_t(s)].t.push_back(t);
          (*trajectories)[first + size_t(s)].frames.push_back(std::move(shapes[size_t(s)]));
        }
      }
    }
  }
  bar.finish();
  return out;
}

}  // namespace genudc
