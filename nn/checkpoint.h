// genudc checkpoints: one safetensors file per save, written atomically (temporary file + rename).
//
// Tensors (all F32): "model.<param>", optional "optim.m.<param>",
// "optim.v.<param>" (AdamW state), optional "ema.<param>". Metadata (string -> string): the caller's
// entries (e.g. "config" = model_config_to_string(cfg), "step", "rng" = rng_state_to_string(rng)) plus
// "format" = "genudc-checkpoint-1", "optim.step" when the optimiser is saved, "ema.decay" with the EMA.
//
// Loading validates and throws FileError "<path>: <problem>" (one line) for: a malformed or truncated
// container, a missing or unexpected tensor, a wrong shape, NaN/inf values, a wrong format, a config
// different from the expected one (naming the first differing key). Nothing is modified unless the
// whole file is valid.
#pragma once
#include <array>
#include <cstdint>
#include <map>
#include <string>

#include "nn/adamw.h"

namespace genudc {
class Rng;
class SafeTensors;
}

namespace genudc::nn {

using Metadata = std::map<std::string, std::string>;

void save_checkpoint(const std::string& path, const Module& model, const Metadata& meta,
                     const AdamW* optimizer = nullptr, const Ema* ema = nullptr);

struct LoadOptions {
  AdamW* optimizer = nullptr;     // restore "optim.*" (required in the file when set)
  Ema* ema = nullptr;             // restore "ema.*" (required in the file when set)
  std::string expected_config;    // if non-empty: JSON that must equal metadata "config"
};

// Loads into `model` (and the optimizer / EMA of `opt`); returns the metadata.
Metadata load_checkpoint(const std::string& path, Module& model, const LoadOptions& opt = {});
// Only the metadata (e.g. to read the config before building the model). Validates the container.
Metadata read_checkpoint_metadata(const std::string& path);
// The same two on a container already parsed (parse_safetensors; errors name st.source): the path
// versions above read and parse the file, then call these. One parse serves several loads (the fuzz target).
Metadata load_checkpoint(const SafeTensors& st, Module& model, const LoadOptions& opt = {});
Metadata checkpoint_metadata(const SafeTensors& st);

// Metadata entries for readers, with errors that name the file and the key (never map::at / stoll):
// FileError "<path>: metadata has no 'key'" or "<path>: metadata 'key' is not a whole number >= min: '...'".
const std::string& metadata_entry(const Metadata& m, const std::string& key, const std::string& path);
int64_t metadata_int(const Metadata& m, const std::string& key, const std::string& path, int64_t min = 0);

// Rng state as 4 hex words "xxxxxxxxxxxxxxxx:..." and back (throws std::invalid_argument).
std::string rng_state_to_string(const Rng& rng);
void rng_state_from_string(const std::string& s, Rng& rng);

}  // namespace genudc::nn
