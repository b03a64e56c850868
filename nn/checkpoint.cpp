#include "nn/checkpoint.h"

#include <cctype>
#include <cerrno>
#include <cinttypes>
#include <cmath>
#include <cstdio>
#include <set>
#include <stdexcept>

#include <nlohmann/json.hpp>

#include "tensor/fileio.h"
#include "tensor/json_text.h"
#include "tensor/rng.h"
#include "tensor/safetensors.h"

namespace genudc::nn {

static const char* kFormat = "genudc-checkpoint-1";

static void add_all(SafeTensors& st, const std::string& prefix, const NamedTensors& tensors) {
  for (const auto& [name, t] : tensors) {
    const Tensor c = t.contiguous();
    st.add(prefix + name, DType::F32, c.shape().vec(), c.data());
  }
}

void save_checkpoint(const std::string& path, const Module& model, const Metadata& meta, const AdamW* optimizer,
                     const Ema* ema) {
  SafeTensors st;
  st.metadata = meta;
  for (const char* reserved : {"format", "optim.step", "ema.decay"})
    if (meta.count(reserved))
      throw std::invalid_argument(std::string("save_checkpoint: metadata key '") + reserved + "' is reserved");
  st.metadata["format"] = kFormat;
  add_all(st, "model.", model.named_parameters());
  if (optimizer) {
    add_all(st, "optim.", optimizer->state());
    st.metadata["optim.step"] = std::to_string(optimizer->step_count());
  }
  if (ema) {
    add_all(st, "ema.", ema->shadow());
    st.metadata["ema.decay"] = std::to_string(ema->decay());
  }
  save_safetensors(path, st);
}

// Reads the named F32 tensors of `st` into fresh Tensors (shapes as `like`), rejecting non-finite values.
static NamedTensors read_all(const SafeTensors& st, const std::string& prefix, const NamedTensors& like,
                             std::set<std::string>& used) {
  NamedTensors out;
  for (const auto& [name, t] : like) {
    const std::string key = prefix + name;
    const StTensor& s = st.get(key, DType::F32, t.shape().vec());  // throws FileError: missing / dtype / shape
    const float* p = s.f32();
    for (int64_t i = 0; i < s.numel(); ++i)
      if (!std::isfinite(p[i]))
        throw FileError(st.source, "tensor '" + key + "' has a non-finite value (" + std::to_string(p[i]) +
                                       ") at element " + std::to_string(i));
    Tensor v = Tensor::empty(t.shape());
    std::copy(p, p + s.numel(), v.data());
    out.emplace_back(name, v);
    used.insert(key);
  }
  return out;
}

static void check_config(const SafeTensors& st, const std::string& expected) {
  auto it = st.metadata.find("config");
  if (it == st.metadata.end()) throw FileError(st.source, "no 'config' in the metadata");
  nlohmann::json have, want;
  try {
    have = parse_json_bounded(it->second);
  } catch (const std::invalid_argument& e) {
    throw FileError(st.source, std::string("metadata 'config' is not valid JSON: ") + e.what());
  }
  want = nlohmann::json::parse(expected);  // the caller's own config: a parse error is a logic error
  if (have == want) return;
  const nlohmann::json patch = nlohmann::json::diff(want, have);
  const nlohmann::json& first = patch.at(0);
  const std::string where = first.at("path").get<std::string>();
  const nlohmann::json pw = want.contains(nlohmann::json::json_pointer(where))
                                ? want.at(nlohmann::json::json_pointer(where)) : nlohmann::json("(absent)");
  const nlohmann::json ph = have.contains(nlohmann::json::json_pointer(where))
                                ? have.at(nlohmann::json::json_pointer(where)) : nlohmann::json("(absent)");
  throw FileError(st.source, "the checkpoint's config differs at '" + where + "': it has " + json_excerpt(ph) +
                                 ", expected " + json_excerpt(pw));
}

static void check_format(const SafeTensors& st) {
  auto fmt = st.metadata.find("format");
  if (fmt == st.metadata.end() || fmt->second != kFormat)
    throw FileError(st.source, std::string("not a genudc checkpoint (metadata 'format' is not '") + kFormat + "')");
}

Metadata load_checkpoint(const std::string& path, Module& model, const LoadOptions& opt) {
  return load_checkpoint(load_safetensors(path), model, opt);
}

Metadata load_checkpoint(const SafeTensors& st, Module& model, const LoadOptions& opt) {
  const std::string& path = st.source;
  check_format(st);
  if (!opt.expected_config.empty()) check_config(st, opt.expected_config);

  // Validate everything before touching the model.
  std::set<std::string> used;
  const NamedTensors params = model.named_parameters();
  const NamedTensors p = read_all(st, "model.", params, used);
  NamedTensors optim, ema;
  int64_t optim_step = 0;
  if (opt.optimizer) {
    optim = read_all(st, "optim.", opt.optimizer->state(), used);
    optim_step = metadata_int(st.metadata, "optim.step", path);
  }
  if (opt.ema) ema = read_all(st, "ema.", opt.ema->shadow(), used);
  for (const auto& [name, t] : st.tensors()) {
    const bool other_part = (!opt.optimizer && name.rfind("optim.", 0) == 0) || (!opt.ema && name.rfind("ema.", 0) == 0);
    if (!used.count(name) && !other_part)
      throw FileError(path, "unexpected tensor '" + name + "' (the checkpoint does not match this model)");
  }

  for (size_t i = 0; i < params.size(); ++i) Tensor(params[i].second).copy_(p[i].second);
  if (opt.optimizer) opt.optimizer->load_state(optim, optim_step);
  if (opt.ema) opt.ema->load_shadow(ema);
  return st.metadata;
}

Metadata read_checkpoint_metadata(const std::string& path) { return checkpoint_metadata(load_safetensors(path)); }

Metadata checkpoint_metadata(const SafeTensors& st) {
  check_format(st);
  return st.metadata;
}

const std::string& metadata_entry(const Metadata& m, const std::string& key, const std::string& path) {
  auto it = m.find(key);
  if (it == m.end()) throw FileError(path, "metadata has no '" + key + "'");
  return it->second;
}

int64_t metadata_int(const Metadata& m, const std::string& key, const std::string& path, int64_t min) {
  const std::string& s = metadata_entry(m, key, path);
  char* end = nullptr;
  errno = 0;
  const long long v = std::strtoll(s.c_str(), &end, 10);
  if (s.empty() || std::isspace(static_cast<unsigned char>(s[0])) || *end != '\0' || errno == ERANGE || v < min)
    throw FileError(path, "metadata '" + key + "' is not a whole number >= " + std::to_string(min) + ": '" +
                              s.substr(0, 40) + (s.size() > 40 ? "...'" : "'"));
  return int64_t(v);
}

std::string rng_state_to_string(const Rng& rng) {
  std::string out;
  char buf[17];
  for (uint64_t w : rng.state()) {
    std::snprintf(buf, sizeof buf, "%016" PRIx64, w);
    out += (out.empty() ? "" : ":") + std::string(buf);
  }
  return out;
}

void rng_state_from_string(const std::string& s, Rng& rng) {
  std::array<uint64_t, 4> st{};
  size_t pos = 0;
  for (int i = 0; i < 4; ++i) {
    const size_t len = 16;
    if (pos + len > s.size() || (i < 3 && (pos + len >= s.size() || s[pos + len] != ':')))
      throw std::invalid_argument("bad RNG state '" + s + "' (expected 4 hex words joined by ':')");
    const std::string word = s.substr(pos, len);
    char* end = nullptr;
    st[i] = std::strtoull(word.c_str(), &end, 16);
    if (*end != '\0') throw std::invalid_argument("bad RNG state '" + s + "' (not hexadecimal)");
    pos += len + 1;
  }
  if (pos - 1 != s.size()) throw std::invalid_argument("bad RNG state '" + s + "' (trailing characters)");
  rng.set_state(st);
}

}  // namespace genudc::nn
