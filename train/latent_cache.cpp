#include "train/latent_cache.h"

#include <algorithm>
#include <cmath>
#include <filesystem>

#include "nn/checkpoint.h"
#include "nn/vae.h"
#include "tensor/autograd.h"
#include "tensor/distributed.h"
#include "tensor/fileio.h"
#include "tensor/precision.h"
#include "tensor/progress.h"
#include "tensor/rng.h"
#include "tensor/safetensors.h"
#include "train/run_folder.h"
#include "train/stage.h"

namespace genudc {

namespace fs = std::filesystem;

namespace {

Tensor encode_or_load(const RunConfig& cfg, const std::vector<UdcGrid>& data, const Split& split,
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
  // The cache is data, not training: fp32 whatever the stage's precision, so one file serves both.
  const PrecisionScope fp32(Precision::fp32);
  Shape ls = cfg.model.latent_shape();
  std::vector<int64_t> dims = ls.vec();
  dims.insert(dims.begin(), int64_t(picks.size()));
  Tensor all = Tensor::empty(Shape(dims));
  const int64_t per = ls.numel();
  Progress bar("encode latents", int64_t(picks.size()), show_progress);
  const size_t chunk = 4;
  for (size_t b = 0; b < picks.size(); b += chunk) {
    std::vector<BatchSampler::Pick> part(picks.begin() + long(b), picks.begin() + long(std::min(picks.size(), b + chunk)));
    Tensor mu = vae.encode_latent(vae_input(cfg.model.joint_fv, data, part)).contiguous();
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

}  // namespace

Tensor cached_latents(const RunConfig& cfg, const std::vector<UdcGrid>& data, const Split& split,
                      const std::string& run_dir, bool show_progress) {
  if (dist::size() == 1) return encode_or_load(cfg, data, split, run_dir, show_progress);
  Tensor z;  // rank 0 encodes (or reads) and writes the cache; the others receive the latents
  dist::agree([&] {
    if (dist::is_root()) z = encode_or_load(cfg, data, split, run_dir, show_progress);
  });
  std::vector<float> flat = dist::is_root() ? z.to_vector() : std::vector<float>();
  dist::broadcast(flat, 0);
  std::vector<int64_t> dims = cfg.model.latent_shape().vec();
  dims.insert(dims.begin(), int64_t(flat.size()) / cfg.model.latent_shape().numel());
  return Tensor::from_vector(Shape(dims), flat);
}

}  // namespace genudc
