#include "trainer.h"

#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <limits>
#include <memory>
#include <sstream>
#include <stdexcept>

#include "nn/checkpoint.h"
#include "nn/unet.h"
#include "nn/vae.h"
#include "tensor/autograd.h"
#include "tensor/fileio.h"
#include "tensor/ops.h"
#include "tensor/progress.h"
#include "tensor/safetensors.h"
#include "train/ddpm.h"
#include "train/loss_plot.h"

namespace genudc {

namespace fs = std::filesystem;

std::string checkpoint_path(const std::string& run_dir, const std::string& stage) {
  return (fs::path(run_dir) / (stage + ".ckpt")).string();
}
std::string loss_csv_path(const std::string& run_dir, const std::string& stage) {
  return (fs::path(run_dir) / (stage + "_loss.csv")).string();
}
std::string latent_cache_path(const std::string& run_dir) { return (fs::path(run_dir) / "latents.safetensors").string(); }

float warmup_lr(const StageConfig& s, int64_t step) {
  if (s.warmup_steps <= 0 || step + 1 >= s.warmup_steps) return s.lr;
  return s.lr * float(step + 1) / float(s.warmup_steps);
}

namespace {

std::string fmt(float v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.9g", double(v));
  return buf;
}

std::vector<std::string> split_str(const std::string& s, char sep) {
  std::vector<std::string> out;
  std::string cur;
  std::istringstream in(s);
  while (std::getline(in, cur, sep)) out.push_back(cur);
  return out;
}

float parse_float(const std::string& s, const std::string& what) {
  char* end = nullptr;
  const float v = std::strtof(s.c_str(), &end);
  if (s.empty() || *end != '\0') throw std::invalid_argument(what + ": bad number '" + s + "'");
  return v;
}

std::vector<std::string> extra_names(const std::string& stage) {
  if (stage == "vae") return {"recon", "kl"};
  return {};
}

// The "loss_log" metadata of checkpoint `path`; errors are FileError naming the file and the line.
std::vector<LossRow> parse_log_csv(const std::string& text, const std::string& path) {
  std::vector<LossRow> log;
  const std::vector<std::string> lines = split_str(text, '\n');
  for (size_t i = 1; i < lines.size(); ++i) {  // line 0 is the header
    if (lines[i].empty()) continue;
    const std::string where = "metadata 'loss_log' line " + std::to_string(i + 1);
    const std::vector<std::string> f = split_str(lines[i], ',');
    if (f.size() < 4) throw FileError(path, where + ": fewer than 4 fields");
    LossRow r;
    char* end = nullptr;
    r.step = std::strtoll(f[0].c_str(), &end, 10);
    if (f[0].empty() || *end != '\0') throw FileError(path, where + ": bad step '" + f[0].substr(0, 40) + "'");
    try {
      r.loss = parse_float(f[1], where);
      r.lr = parse_float(f[2], where);
      r.grad_norm = parse_float(f[3], where);
      for (size_t k = 4; k < f.size(); ++k) r.extra.push_back(parse_float(f[k], where));
    } catch (const std::invalid_argument& e) {
      throw FileError(path, e.what());
    }
    log.push_back(r);
  }
  return log;
}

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

// ------------------------------------------------------------------------------------------ stages

class Stage {
 public:
  virtual ~Stage() = default;
  virtual nn::Module& model() = 0;
  virtual nn::Ema* ema() { return nullptr; }
  // The loss of update `step` (0-based); stage-specific extras appended to `extra`.
  virtual Tensor loss(int64_t step, Rng& rng, std::vector<float>& extra) = 0;
  virtual nn::Metadata meta() const { return {}; }
  virtual void check_meta(const nn::Metadata& m, const std::string& path) const {}
};

class VaeStage : public Stage {
 public:
  VaeStage(const RunConfig& cfg, const std::vector<UdcGrid>& data, const Split& split, Rng& init)
      : data_(data),
        sampler_(split.train, cfg.vae.batch_size, cfg.vae.seed, augment_symmetries(cfg.data)),
        joint_(cfg.model.joint_fv),
        vae_(cfg.model, init) {}
  nn::Module& model() override { return vae_; }
  Tensor loss(int64_t step, Rng& rng, std::vector<float>& extra) override {
    const auto picks = sampler_.batch(step);
    Tensor x;
    if (joint_) {
      Tensor f, v;
      batch_fv(data_, picks, f, v);
      x = concat({f, v}, 1);
    } else {
      x = batch_f(data_, picks);
    }
    nn::VaeLoss l = vae_.loss(x, rng);
    extra.push_back(l.recon.item());
    extra.push_back(l.kl.item());
    return l.total;
  }

 private:
  const std::vector<UdcGrid>& data_;
  BatchSampler sampler_;
  bool joint_;
  nn::Vae vae_;
};

class RefinerStage : public Stage {
 public:
  RefinerStage(const RunConfig& cfg, const std::vector<UdcGrid>& data, const Split& split, Rng& init)
      : data_(data),
        sampler_(split.train, cfg.refiner.batch_size, cfg.refiner.seed,
                 augment_symmetries(cfg.data)),
        net_(nn::make_refiner(cfg.model, init)) {}
  nn::Module& model() override { return *net_; }
  Tensor loss(int64_t step, Rng&, std::vector<float>&) override {
    Tensor f, v;
    batch_fv(data_, sampler_.batch(step), f, v);
    return nn::refiner_loss(net_->forward(f), v, vertex_mask(f));
  }

 private:
  const std::vector<UdcGrid>& data_;
  BatchSampler sampler_;
  std::unique_ptr<nn::UNet3d> net_;
};

// The VAE input of the training items (and their cached symmetric copies), encoded to mu.
// Cache: RUN_DIR/latents.safetensors with the items and the VAE checkpoint's step in its metadata.
Tensor cached_latents(const RunConfig& cfg, const std::vector<UdcGrid>& data, const Split& split,
                      const std::string& run_dir, bool show_progress) {
  const std::string vae_ckpt = checkpoint_path(run_dir, "vae");
  if (!fs::exists(vae_ckpt)) throw FileError(vae_ckpt, "missing: train the vae stage first");
  const nn::Metadata vae_meta = nn::read_checkpoint_metadata(vae_ckpt);
  // Picks: every training item, copy 0 as is, copies 1.. with distinct non-identity symmetries of the
  // augmentation mode (a seeded shuffle per item); never more copies than the mode has symmetries.
  std::vector<BatchSampler::Pick> picks;
  std::string items;
  const std::vector<int> allowed = augment_symmetries(cfg.data);
  const std::vector<int> others(allowed.begin() + 1, allowed.end());  // allowed[0] is the identity
  for (int item : split.train) {
    std::vector<int> order = others;
    Rng r(cfg.data.seed * 1000003ULL + uint64_t(item) * 131ULL);
    for (size_t i = order.size(); i > 1; --i) std::swap(order[i - 1], order[size_t(r.below(i))]);
    const size_t copies = std::min(size_t(cfg.ddpm.latent_copies), allowed.size());
    for (size_t c = 0; c < copies; ++c) {
      const int sym = c == 0 ? 0 : order[c - 1];
      picks.push_back({item, sym});
      items += data[size_t(item)].name + ":" + std::to_string(sym) + ";";
    }
  }
  const std::string key = "vae_step=" + nn::metadata_entry(vae_meta, "step", vae_ckpt) +
                          " vae_last=" + nn::metadata_entry(vae_meta, "last_loss", vae_ckpt);
  const std::string path = latent_cache_path(run_dir);
  if (fs::exists(path)) {
    SafeTensors st = load_safetensors(path);
    if (st.metadata.count("key") && st.metadata.at("key") == key && st.metadata.count("items") &&
        st.metadata.at("items") == items) {
      const StTensor& z = st.get("latents", DType::F32);
      std::vector<int64_t> want = cfg.model.latent_shape().vec();
      want.insert(want.begin(), int64_t(picks.size()));
      if (z.shape != want) throw FileError(path, "latents have the wrong shape; delete the file to re-encode");
      Tensor out = Tensor::empty(Shape(want));
      std::copy(z.f32(), z.f32() + out.numel(), out.data());
      for (int64_t i = 0; i < out.numel(); ++i)
        if (!std::isfinite(out.data()[i])) throw FileError(path, "latents hold NaN/inf");
      return out;
    }
  }
  Rng init(0);
  nn::Vae vae(cfg.model, init);
  nn::LoadOptions lo;
  lo.expected_config = nn::model_config_to_string(cfg.model);
  nn::load_checkpoint(vae_ckpt, vae, lo);
  vae.eval();
  NoGradGuard no_grad;
  Shape ls = cfg.model.latent_shape();
  std::vector<int64_t> dims = ls.vec();
  dims.insert(dims.begin(), int64_t(picks.size()));
  Tensor all = Tensor::empty(Shape(dims));
  const int64_t per = ls.numel();
  Progress bar("encode latents", int64_t(picks.size()), show_progress);
  const size_t chunk = 4;
  for (size_t b = 0; b < picks.size(); b += chunk) {
    std::vector<BatchSampler::Pick> part(picks.begin() + long(b), picks.begin() + long(std::min(picks.size(), b + chunk)));
    Tensor x;
    if (cfg.model.joint_fv) {
      Tensor f, v;
      batch_fv(data, part, f, v);
      x = concat({f, v}, 1);
    } else {
      x = batch_f(data, part);
    }
    Tensor mu = vae.encode_latent(x).contiguous();
    std::copy(mu.data(), mu.data() + mu.numel(), all.data() + int64_t(b) * per);
    bar.tick(int64_t(part.size()));
  }
  bar.finish();
  SafeTensors st;
  st.metadata["key"] = key;
  st.metadata["items"] = items;
  st.add("latents", DType::F32, dims, all.data());
  save_safetensors(path, st);
  return all;
}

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
  Tensor loss(int64_t step, Rng& rng, std::vector<float>&) override {
    std::vector<int> rows;
    for (const auto& p : sampler_.batch(step)) rows.push_back(p.item);
    NoisedBatch nb = noise_batch(schedule_, gather_rows(latents_, rows), rng);
    return l1_loss(net_->forward(nb.x_t, timesteps_tensor(nb.t)), nb.eps);
  }
  nn::Metadata meta() const override { return {{"latent_stats", stats_.to_string()}}; }
  void check_meta(const nn::Metadata& m, const std::string& path) const override {
    if (!m.count("latent_stats") || m.at("latent_stats") != stats_.to_string())
      throw FileError(path, "latent statistics differ from the cached latents (the VAE or the data changed)");
  }

 private:
  static std::vector<int> all_rows(int64_t n) {
    std::vector<int> r(static_cast<size_t>(n));
    for (int64_t i = 0; i < n; ++i) r[size_t(i)] = int(i);
    return r;
  }
  DdpmSchedule schedule_;
  Tensor latents_;
  LatentStats stats_;
  BatchSampler sampler_;
  std::unique_ptr<nn::UNet3d> net_;
  nn::Ema ema_;
};

// One update: loss, backward, clipping (the norm is always measured), AdamW, EMA. Fills row.loss,
// row.grad_norm and the extras; row.lr must be set. A non-finite loss skips the update.
void optimisation_step(Stage& impl, nn::AdamW& optim, const std::vector<Tensor>& params, const StageConfig& sc,
                       int64_t step, Rng& rng, LossRow& row) {
  optim.set_lr(row.lr);
  optim.zero_grad();
  Tensor loss = impl.loss(step, rng, row.extra);
  row.loss = loss.item();
  if (!std::isfinite(row.loss)) return;
  loss.backward();
  row.grad_norm = nn::clip_grad_norm(params, sc.grad_clip > 0 ? sc.grad_clip : std::numeric_limits<float>::max());
  optim.step();
  if (nn::Ema* ema = impl.ema()) ema->update(impl.model());
}

// RUN_DIR/config.json: written on first use; a later stage must use the same run config.
void check_run_dir(const RunConfig& cfg, const std::string& run_dir) {
  fs::create_directories(run_dir);
  const std::string path = (fs::path(run_dir) / "config.json").string();
  const std::string text = run_config_to_json_text(cfg);
  if (fs::exists(path)) {
    // Compared as parsed: a folder written before a key with a default existed still matches.
    if (run_config_to_json_text(load_run_config(path)) != text)
      throw FileError(path, "this run folder was made with a different config; use a new --out folder");
    return;
  }
  write_file_atomic(path, text);
}

}  // namespace

std::string loss_log_csv(const std::string& stage, const std::vector<LossRow>& log) {
  std::string s = "step,loss,lr,grad_norm";
  for (const std::string& n : extra_names(stage)) s += "," + n;
  s += "\n";
  for (const LossRow& r : log) {
    s += std::to_string(r.step) + "," + fmt(r.loss) + "," + fmt(r.lr) + "," + fmt(r.grad_norm);
    for (float e : r.extra) s += "," + fmt(e);
    s += "\n";
  }
  return s;
}

TrainResult train_stage(const std::string& stage, const RunConfig& cfg, const std::vector<UdcGrid>& data,
                        const TrainOptions& opt) {
  const StageConfig& sc = cfg.stage(stage);
  if (stage == "refiner" && cfg.model.joint_fv)
    throw std::invalid_argument("the joint_fv ablation has no refiner (V comes from the VAE decoder)");
  if (data.empty()) throw std::invalid_argument("no training data");
  if (data.front().X != cfg.model.resolution)
    throw std::invalid_argument("data resolution " + std::to_string(data.front().X) + " but the config's model.resolution is " +
                                std::to_string(cfg.model.resolution));
  check_run_dir(cfg, opt.run_dir);
  const auto t0 = std::chrono::steady_clock::now();
  const Split split = make_split(int(data.size()), cfg.data.holdout_fraction, cfg.data.seed);
  Rng init(sc.seed);
  std::unique_ptr<Stage> impl;
  if (stage == "vae") impl = std::make_unique<VaeStage>(cfg, data, split, init);
  if (stage == "refiner") impl = std::make_unique<RefinerStage>(cfg, data, split, init);
  if (stage == "diffusion")
    impl = std::make_unique<DiffusionStage>(cfg, cached_latents(cfg, data, split, opt.run_dir, opt.progress), init);
  nn::Module& model = impl->model();
  model.train();
  nn::AdamW optim(model.named_parameters(), nn::AdamWOptions(sc.lr).weight_decay(sc.weight_decay));
  Rng rng(sc.seed ^ 0x7a11ULL);

  TrainResult res;
  res.stage = stage;
  res.checkpoint = checkpoint_path(opt.run_dir, stage);
  res.steps = opt.steps > 0 ? opt.steps : sc.steps;
  if (fs::exists(res.checkpoint) && !opt.resume)
    throw FileError(res.checkpoint, "exists; pass --resume to continue it or use a new --out folder");
  if (opt.resume) {
    if (!fs::exists(res.checkpoint)) throw FileError(res.checkpoint, "no checkpoint to resume from");
    nn::LoadOptions lo;
    lo.optimizer = &optim;
    lo.ema = impl->ema();
    lo.expected_config = nn::model_config_to_string(cfg.model);
    const nn::Metadata m = nn::load_checkpoint(res.checkpoint, model, lo);
    if (m.count("stage") == 0 || m.at("stage") != stage)
      throw FileError(res.checkpoint, "is not a " + stage + " checkpoint");
    impl->check_meta(m, res.checkpoint);
    res.start_step = nn::metadata_int(m, "step", res.checkpoint);
    try {
      nn::rng_state_from_string(nn::metadata_entry(m, "rng", res.checkpoint), rng);
    } catch (const std::invalid_argument& e) {
      throw FileError(res.checkpoint, std::string("metadata 'rng': ") + e.what());
    }
    res.log = parse_log_csv(nn::metadata_entry(m, "loss_log", res.checkpoint), res.checkpoint);
    if (int64_t(res.log.size()) != res.start_step) throw FileError(res.checkpoint, "loss log does not match the step");
    if (res.start_step > res.steps)
      throw FileError(res.checkpoint, "is at step " + std::to_string(res.start_step) + ", beyond " +
                                          (opt.steps > 0 ? "--steps " : "the config's steps ") + std::to_string(res.steps) +
                                          ": give at least " + std::to_string(res.start_step) + " steps to resume it");
  }
  const std::vector<Tensor> params = model.parameters();
  auto save = [&](int64_t step) {
    nn::Metadata m = impl->meta();
    m["config"] = nn::model_config_to_string(cfg.model);
    m["run_config"] = run_config_to_json_text(cfg);
    m["stage"] = stage;
    m["step"] = std::to_string(step);
    m["rng"] = nn::rng_state_to_string(rng);
    m["loss_log"] = loss_log_csv(stage, res.log);
    m["last_loss"] = res.log.empty() ? "" : fmt(res.log.back().loss);
    nn::save_checkpoint(res.checkpoint, model, m, &optim, impl->ema());
    write_file_atomic(loss_csv_path(opt.run_dir, stage), loss_log_csv(stage, res.log));
  };

  Progress bar("train " + stage, std::max<int64_t>(0, res.steps - res.start_step), opt.progress);
  for (int64_t step = res.start_step; step < res.steps; ++step) {
    LossRow row;
    row.step = step + 1;
    row.lr = warmup_lr(sc, step);
    optimisation_step(*impl, optim, params, sc, step, rng, row);
    if (!std::isfinite(row.loss))
      throw std::runtime_error(stage + ": the loss is not finite at step " + std::to_string(step + 1) +
                               " (lower the lr in the config?)");
    res.log.push_back(row);
    bar.tick();
    bar.set_status("loss " + fmt(row.loss));
    if ((step + 1) % sc.checkpoint_every == 0 || step + 1 == res.steps) save(step + 1);
  }
  bar.finish();
  if (res.start_step >= res.steps && !res.log.empty()) write_file_atomic(loss_csv_path(opt.run_dir, stage), loss_log_csv(stage, res.log));
  std::vector<float> losses;
  for (const LossRow& r : res.log) losses.push_back(r.loss);
  write_loss_plot((fs::path(opt.run_dir) / (stage + "_loss.png")).string(), losses, stage_loss_labels(stage));
  res.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return res;
}

// ------------------------------------------------------------------------------------ StepRunner

struct StepRunner::Impl {
  Impl(const std::string& stage, const RunConfig& c, const std::vector<UdcGrid>& data)
      : cfg(c), sc(c.stage(stage)), init(sc.seed), rng(sc.seed ^ 0x7a11ULL) {
    split.train.resize(data.size());
    for (size_t i = 0; i < data.size(); ++i) split.train[i] = int(i);
    if (stage == "vae") impl = std::make_unique<VaeStage>(cfg, data, split, init);
    if (stage == "refiner") impl = std::make_unique<RefinerStage>(cfg, data, split, init);
    if (stage == "diffusion") {
      std::vector<int64_t> dims = cfg.model.latent_shape().vec();
      dims.insert(dims.begin(), int64_t(std::max<int>(8, sc.batch_size)));
      impl = std::make_unique<DiffusionStage>(cfg, Tensor::normal(Shape(dims), 0, 1, init), init);
    }
    if (!impl) throw std::invalid_argument("unknown stage '" + stage + "'");
    impl->model().train();
    optim = std::make_unique<nn::AdamW>(impl->model().named_parameters(),
                                        nn::AdamWOptions(sc.lr).weight_decay(sc.weight_decay));
    params = impl->model().parameters();
  }
  RunConfig cfg;
  StageConfig sc;
  Rng init, rng;
  Split split;
  std::unique_ptr<Stage> impl;
  std::unique_ptr<nn::AdamW> optim;
  std::vector<Tensor> params;
  int64_t step = 0;
};

StepRunner::StepRunner(const std::string& stage, const RunConfig& cfg, const std::vector<UdcGrid>& data)
    : impl_(std::make_unique<Impl>(stage, cfg, data)) {}
StepRunner::~StepRunner() = default;

float StepRunner::step() {
  LossRow row;
  row.lr = warmup_lr(impl_->sc, impl_->step);
  optimisation_step(*impl_->impl, *impl_->optim, impl_->params, impl_->sc, impl_->step, impl_->rng, row);
  ++impl_->step;
  return row.loss;
}

int64_t StepRunner::parameter_count() const { return impl_->impl->model().parameter_count(); }

// ------------------------------------------------------------------------------------ LatentStats

LatentStats LatentStats::of(const Tensor& z, const std::string& mode) {
  if (mode != "minmax" && mode != "std") throw std::invalid_argument("latent normalisation must be minmax or std, got '" + mode + "'");
  const int64_t N = z.size(0), C = z.size(1), per = z.numel() / (N * C);
  LatentStats s;
  s.mode = mode;
  const float* p = z.data();
  std::vector<double> sum(size_t(C), 0.0), sum2(size_t(C), 0.0);
  s.min.assign(size_t(C), std::numeric_limits<float>::max());
  s.max.assign(size_t(C), std::numeric_limits<float>::lowest());
  for (int64_t n = 0; n < N; ++n)
    for (int64_t c = 0; c < C; ++c)
      for (int64_t i = 0; i < per; ++i) {
        const float v = p[(n * C + c) * per + i];
        s.min[size_t(c)] = std::min(s.min[size_t(c)], v);
        s.max[size_t(c)] = std::max(s.max[size_t(c)], v);
        sum[size_t(c)] += v;
        sum2[size_t(c)] += double(v) * v;
      }
  if (mode == "minmax") return s;
  const double cnt = double(N * per);
  s.bound = 0;
  for (int64_t c = 0; c < C; ++c) {
    const double m = sum[size_t(c)] / cnt, var = std::max(0.0, sum2[size_t(c)] / cnt - m * m);
    s.mean.push_back(float(m));
    s.std.push_back(float(std::sqrt(var) > 1e-8 ? std::sqrt(var) : 1.0));
    s.bound = std::max({s.bound, (s.max[size_t(c)] - s.mean.back()) / s.std.back(), (s.mean.back() - s.min[size_t(c)]) / s.std.back()});
  }
  s.min.clear();
  s.max.clear();
  return s;
}

namespace {
// Applies z = a_c * z + b_c per channel.
void affine_channels(Tensor& z, const std::vector<float>& a, const std::vector<float>& b) {
  const int64_t N = z.size(0), C = z.size(1), per = z.numel() / (N * C);
  if (int64_t(a.size()) != C) throw std::invalid_argument("latent statistics for " + std::to_string(a.size()) +
                                                          " channels, latents have " + std::to_string(C));
  float* p = z.data();
  for (int64_t n = 0; n < N; ++n)
    for (int64_t c = 0; c < C; ++c)
      for (int64_t i = 0; i < per; ++i) p[(n * C + c) * per + i] = a[size_t(c)] * p[(n * C + c) * per + i] + b[size_t(c)];
}
float span(float lo, float hi) { return hi - lo > 1e-8f ? hi - lo : 1.0f; }
std::string floats(const std::vector<float>& v) {
  std::string s;
  for (size_t c = 0; c < v.size(); ++c) s += (c ? "," : "") + fmt(v[c]);
  return s;
}
std::vector<float> parse_floats(const std::string& s) {
  std::vector<float> out;
  for (const std::string& v : split_str(s, ',')) out.push_back(parse_float(v, "latent statistics"));
  return out;
}
}  // namespace

void LatentStats::normalize(Tensor& z) const {
  const size_t C = mode == "std" ? mean.size() : min.size();
  std::vector<float> a(C), b(C);
  for (size_t c = 0; c < C; ++c) {
    if (mode == "std") {
      a[c] = 1.0f / std[c];
      b[c] = -mean[c] / std[c];
    } else {
      a[c] = 2.0f / span(min[c], max[c]);
      b[c] = -1.0f - a[c] * min[c];
    }
  }
  affine_channels(z, a, b);
}

void LatentStats::denormalize(Tensor& z) const {
  const size_t C = mode == "std" ? mean.size() : min.size();
  std::vector<float> a(C), b(C);
  for (size_t c = 0; c < C; ++c) {
    if (mode == "std") {
      a[c] = std[c];
      b[c] = mean[c];
    } else {
      a[c] = 0.5f * span(min[c], max[c]);
      b[c] = min[c] + a[c];
    }
  }
  affine_channels(z, a, b);
}

std::string LatentStats::to_string() const {
  if (mode == "std") return "std;" + floats(mean) + ";" + floats(std) + ";" + fmt(bound);
  return floats(min) + ";" + floats(max);
}

LatentStats LatentStats::from_string(const std::string& s) {
  const std::vector<std::string> parts = split_str(s, ';');
  LatentStats out;
  if (!parts.empty() && parts[0] == "std") {
    if (parts.size() != 4) throw std::invalid_argument("latent statistics: expected 'std;mean,...;std,...;bound'");
    out.mode = "std";
    out.mean = parse_floats(parts[1]);
    out.std = parse_floats(parts[2]);
    out.bound = parse_float(parts[3], "latent statistics");
    if (out.mean.size() != out.std.size() || out.mean.empty())
      throw std::invalid_argument("latent statistics: mean and std counts differ");
    for (size_t c = 0; c < out.mean.size(); ++c)
      if (!std::isfinite(out.mean[c]) || !(out.std[c] > 0) || !std::isfinite(out.std[c]))
        throw std::invalid_argument("latent statistics: channel " + std::to_string(c) + " has a bad mean or std");
    if (!(out.bound > 0) || !std::isfinite(out.bound)) throw std::invalid_argument("latent statistics: bad bound");
    return out;
  }
  if (parts.size() != 2) throw std::invalid_argument("latent statistics: expected 'min,...;max,...'");
  out.min = parse_floats(parts[0]);
  out.max = parse_floats(parts[1]);
  if (out.min.size() != out.max.size() || out.min.empty())
    throw std::invalid_argument("latent statistics: min and max counts differ");
  for (size_t c = 0; c < out.min.size(); ++c)
    if (!std::isfinite(out.min[c]) || !std::isfinite(out.max[c]) || out.min[c] > out.max[c])
      throw std::invalid_argument("latent statistics: channel " + std::to_string(c) + " has min > max or NaN");
  return out;
}

}  // namespace genudc
