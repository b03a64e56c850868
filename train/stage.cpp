#include "train/stage.h"

#include <algorithm>
#include <stdexcept>

#include "nn/unet.h"
#include "nn/vae.h"
#include "tensor/fileio.h"
#include "tensor/ops.h"
#include "train/ddpm.h"
#include "train/latent_stats.h"

namespace genudc {

Tensor vae_input(bool joint_fv, const std::vector<UdcGrid>& data, const std::vector<BatchSampler::Pick>& picks) {
  if (!joint_fv) return batch_f(data, picks);
  Tensor f, v;
  batch_fv(data, picks, f, v);
  return concat({f, v}, 1);
}

namespace {

// Copies rows `rows` of a (M, ...) tensor into a new (rows.size(), ...) tensor.
Tensor gather_rows(const Tensor& all, const std::vector<int>& rows) {
  Shape s = all.shape();
  const int64_t per = all.numel() / s[0];
  s[0] = int64_t(rows.size());
  Tensor out = Tensor::empty(s);
  for (size_t i = 0; i < rows.size(); ++i)
    std::copy(all.data() + rows[i] * per, all.data() + (rows[i] + 1) * per, out.data() + int64_t(i) * per);
  return out;
}

Tensor timesteps_tensor(const std::vector<int>& t) {
  std::vector<float> v(t.begin(), t.end());
  return Tensor::from_vector({int64_t(t.size())}, v);
}

// Samples [first, last) of a batch.
std::vector<BatchSampler::Pick> part(const std::vector<BatchSampler::Pick>& picks, int first, int last) {
  return {picks.begin() + first, picks.begin() + last};
}

std::vector<int> all_rows(int64_t n) {
  std::vector<int> r(static_cast<size_t>(n));
  for (int64_t i = 0; i < n; ++i) r[size_t(i)] = int(i);
  return r;
}

class VaeStage : public Stage {
 public:
  VaeStage(const RunConfig& cfg, const std::vector<UdcGrid>& data, const Split& split, Rng& init)
      : data_(data),
        sampler_(split.train, cfg.vae.batch_size, cfg.vae.seed, augment_symmetries(cfg.data)),
        joint_fv_(cfg.model.joint_fv),
        vae_(cfg.model, init) {}
  nn::Module& model() override { return vae_; }
  Tensor loss(int64_t step, int first, int last, Rng& rng, std::vector<float>& extra) override {
    nn::VaeLoss l = vae_.loss(vae_input(joint_fv_, data_, part(sampler_.batch(step), first, last)), rng);
    extra.push_back(l.recon.item());
    extra.push_back(l.kl.item());
    return l.total;
  }

 private:
  const std::vector<UdcGrid>& data_;
  BatchSampler sampler_;
  bool joint_fv_;
  nn::Vae vae_;
};

class RefinerStage : public Stage {
 public:
  RefinerStage(const RunConfig& cfg, const std::vector<UdcGrid>& data, const Split& split, Rng& init)
      : data_(data),
        sampler_(split.train, cfg.refiner.batch_size, cfg.refiner.seed, augment_symmetries(cfg.data)),
        net_(nn::make_refiner(cfg.model, init)) {}
  nn::Module& model() override { return *net_; }
  Tensor loss(int64_t step, int first, int last, Rng&, std::vector<float>&) override {
    Tensor f, v;
    batch_fv(data_, part(sampler_.batch(step), first, last), f, v);
    return nn::refiner_loss(net_->forward(f), v, vertex_mask(f));
  }

 private:
  const std::vector<UdcGrid>& data_;
  BatchSampler sampler_;
  std::unique_ptr<nn::UNet3d> net_;
};

class DiffusionStage : public Stage {
 public:
  // latents: (M, c, r, r, r), the VAE means of the training items (not yet normalised).
  DiffusionStage(const RunConfig& cfg, Tensor latents, Rng& init)
      : schedule_(DdpmSchedule::linear(cfg.ddpm.timesteps, cfg.ddpm.beta_start, cfg.ddpm.beta_end)),
        latents_(std::move(latents)),
        stats_(LatentStats::of(latents_, cfg.ddpm.latent_norm)),
        sampler_(all_rows(latents_.size(0)), cfg.diffusion.batch_size, cfg.diffusion.seed),
        net_(nn::make_diffusion_unet(cfg.model, init)),
        ema_(*net_, cfg.ddpm.ema_decay) {
    stats_.normalize(latents_);
  }
  nn::Module& model() override { return *net_; }
  nn::Ema* ema() override { return &ema_; }
  Tensor loss(int64_t step, int first, int last, Rng& rng, std::vector<float>&) override {
    std::vector<int> rows;
    for (const auto& p : part(sampler_.batch(step), first, last)) rows.push_back(p.item);
    NoisedBatch nb = noise_batch(schedule_, gather_rows(latents_, rows), rng);
    return l1_loss(net_->forward(nb.x_t, timesteps_tensor(nb.t)), nb.eps);
  }
  nn::Metadata meta() const override { return {{"latent_stats", stats_.to_string()}}; }
  void check_meta(const nn::Metadata& m, const std::string& path) const override {
    if (!m.count("latent_stats") || m.at("latent_stats") != stats_.to_string())
      throw FileError(path, "latent statistics differ from the cached latents (the VAE or the data changed)");
  }

 private:
  DdpmSchedule schedule_;
  Tensor latents_;
  LatentStats stats_;
  BatchSampler sampler_;
  std::unique_ptr<nn::UNet3d> net_;
  nn::Ema ema_;
};

}  // namespace

std::unique_ptr<Stage> make_stage(const std::string& name, const RunConfig& cfg, const std::vector<UdcGrid>& data,
                                  const Split& split, Rng& init, const std::function<Tensor()>& diffusion_latents) {
  if (name == "vae") return std::make_unique<VaeStage>(cfg, data, split, init);
  if (name == "refiner") return std::make_unique<RefinerStage>(cfg, data, split, init);
  if (name == "diffusion") {
    Tensor z = diffusion_latents();
    return std::make_unique<DiffusionStage>(cfg, std::move(z), init);
  }
  throw std::invalid_argument("unknown stage '" + name + "'");
}

}  // namespace genudc
