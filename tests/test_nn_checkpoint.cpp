// nn checkpoints: round trip of model + AdamW state + EMA + metadata, and every corruption rejected
// with a one-line error naming the file (truncated, wrong shapes, missing / unexpected tensors,
// NaN, wrong config, not a checkpoint) without touching the model. Also AdamW state and EMA swap.
#include <catch2/catch.hpp>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <nlohmann/json.hpp>
#include <unistd.h>

#include "nn/checkpoint.h"
#include "nn/unet.h"
#include "tensor/fileio.h"
#include "tensor/ops.h"
#include "tensor/rng.h"
#include "tensor/safetensors.h"

using namespace genudc;
using namespace genudc::nn;
namespace fs = std::filesystem;

namespace {

struct TempDir {
  fs::path path;
  TempDir() {
    path = fs::temp_directory_path() / ("genudc_nn_ckpt_" + std::to_string(::getpid()) + "_" +
                                        std::to_string(reinterpret_cast<uintptr_t>(this)));
    fs::create_directories(path);
  }
  ~TempDir() { fs::remove_all(path); }
  std::string file(const std::string& name) const { return (path / name).string(); }
};

const UNetConfig kCfg{4, {1, 2}, 1, {2}, 2, 2, true};
const UNetIO kIo{2, 2, 4, true};

std::string config_json(const UNetConfig& c) { return nlohmann::json(c).dump(); }

// One training step so that the optimiser state and the EMA are non-trivial.
void train_step(UNet3d& m, AdamW& opt, Ema& ema, Rng& rng) {
  Tensor x = Tensor::normal({2, 2, 4, 4, 4}, 0, 1, rng);
  Tensor t = Tensor::from_vector({2}, {1.0f, 500.0f});
  l1_loss(m.forward(x, t), x).backward();
  opt.step();
  opt.zero_grad();
  ema.update(m);
}

std::string load_error(const std::string& path, Module& m, const LoadOptions& o = {}) {
  try {
    load_checkpoint(path, m, o);
  } catch (const FileError& e) {
    return e.what();
  }
  return "no error";
}

}  // namespace

TEST_CASE("checkpoint: round trip of parameters, optimiser state, EMA and metadata", "[nn][checkpoint]") {
  TempDir dir;
  Rng rng(1);
  UNet3d a(kCfg, kIo, rng);
  AdamW opt_a(a.named_parameters(), AdamWOptions(1e-2f));
  Ema ema_a(a, 0.9f);
  train_step(a, opt_a, ema_a, rng);
  train_step(a, opt_a, ema_a, rng);
  Rng state_rng(77);
  state_rng.next_u64();
  const std::string path = dir.file("ckpt.safetensors");
  save_checkpoint(path, a, {{"config", config_json(kCfg)}, {"step", "2"}, {"rng", rng_state_to_string(state_rng)}},
                  &opt_a, &ema_a);

  Rng rng_b(2);
  UNet3d b(kCfg, kIo, rng_b);
  AdamW opt_b(b.named_parameters(), AdamWOptions(1e-2f));
  Ema ema_b(b, 0.9f);
  LoadOptions lo;
  lo.optimizer = &opt_b;
  lo.ema = &ema_b;
  lo.expected_config = config_json(kCfg);
  const Metadata meta = load_checkpoint(path, b, lo);
  REQUIRE(meta.at("step") == "2");
  Rng restored(0);
  rng_state_from_string(meta.at("rng"), restored);
  REQUIRE(restored.next_u64() == state_rng.next_u64());
  REQUIRE(opt_b.step_count() == 2);
  const NamedTensors pa = a.named_parameters(), pb = b.named_parameters();
  for (size_t i = 0; i < pa.size(); ++i) REQUIRE(pa[i].second.to_vector() == pb[i].second.to_vector());
  const NamedTensors sa = opt_a.state(), sb = opt_b.state();
  for (size_t i = 0; i < sa.size(); ++i) REQUIRE(sa[i].second.to_vector() == sb[i].second.to_vector());
  for (size_t i = 0; i < pa.size(); ++i)
    REQUIRE(ema_a.shadow()[i].second.to_vector() == ema_b.shadow()[i].second.to_vector());
  // Continuing from the checkpoint gives the same bits as continuing the original.
  Rng ra(5), rb(5);
  train_step(a, opt_a, ema_a, ra);
  train_step(b, opt_b, ema_b, rb);
  for (size_t i = 0; i < pa.size(); ++i) REQUIRE(pa[i].second.to_vector() == pb[i].second.to_vector());
  REQUIRE(read_checkpoint_metadata(path).at("format") == "genudc-checkpoint-1");
  REQUIRE_THROWS_AS(rng_state_from_string("12:34", restored), std::invalid_argument);

  // The entries on a parsed container (what the path versions call; the fuzz target's entry) load the
  // same as the path versions: c from the container, d from the file.
  const SafeTensors st = parse_safetensors(read_file_bytes(path), path);
  REQUIRE(checkpoint_metadata(st) == read_checkpoint_metadata(path));
  Rng rng_c(3), rng_d(4);
  UNet3d c(kCfg, kIo, rng_c), d(kCfg, kIo, rng_d);
  AdamW opt_c(c.named_parameters(), AdamWOptions(1e-2f)), opt_d(d.named_parameters(), AdamWOptions(1e-2f));
  Ema ema_c(c, 0.9f), ema_d(d, 0.9f);
  lo.optimizer = &opt_c;
  lo.ema = &ema_c;
  REQUIRE(load_checkpoint(st, c, lo) == meta);
  lo.optimizer = &opt_d;
  lo.ema = &ema_d;
  REQUIRE(load_checkpoint(path, d, lo) == meta);
  REQUIRE(opt_c.step_count() == 2);
  REQUIRE(opt_d.step_count() == 2);
  const NamedTensors pc = c.named_parameters(), pd = d.named_parameters();
  for (size_t i = 0; i < pc.size(); ++i) REQUIRE(pc[i].second.to_vector() == pd[i].second.to_vector());
  for (size_t i = 0; i < pc.size(); ++i)
    REQUIRE(ema_c.shadow()[i].second.to_vector() == ema_d.shadow()[i].second.to_vector());
}

TEST_CASE("checkpoint: corrupted files are rejected with one line naming the file", "[nn][checkpoint]") {
  TempDir dir;
  Rng rng(3);
  UNet3d model(kCfg, kIo, rng);
  AdamW opt(model.named_parameters(), AdamWOptions());
  const std::string good = dir.file("good.safetensors");
  save_checkpoint(good, model, {{"config", config_json(kCfg)}}, &opt);
  const std::vector<uint8_t> bytes = read_file_bytes(good);
  const std::vector<float> before = model.named_parameters()[0].second.to_vector();

  Rng rng2(4);
  UNet3d target(kCfg, kIo, rng2);
  const std::vector<float> target_before = target.named_parameters()[0].second.to_vector();

  SECTION("truncated") {
    const std::string p = dir.file("trunc.safetensors");
    write_file_atomic(p, bytes.data(), bytes.size() - 100);
    const std::string e = load_error(p, target);
    REQUIRE_THAT(e, Catch::StartsWith(p + ": "));
    REQUIRE_THAT(e, Catch::Contains("truncated") || Catch::Contains("exceeds") || Catch::Contains("outside"));
    write_file_atomic(p, bytes.data(), 5);
    REQUIRE_THAT(load_error(p, target), Catch::StartsWith(p + ": ") && Catch::Contains("truncated"));
  }
  SECTION("wrong shapes (another architecture)") {
    UNetConfig wider = kCfg;
    wider.base_channels = 6;
    Rng r(5);
    UNet3d other(wider, kIo, r);
    const std::string e = load_error(good, other);
    REQUIRE_THAT(e, Catch::StartsWith(good + ": tensor 'model.") && Catch::Contains("has shape"));
  }
  SECTION("missing and unexpected tensors") {
    SafeTensors st = load_safetensors(good);
    SafeTensors cut;
    cut.metadata = st.metadata;
    for (const auto& [name, t] : st.tensors())
      if (name != "model.mid.attn.qkv.weight") cut.add(name, t.dtype, t.shape, t.bytes.data());
    const std::string p = dir.file("missing.safetensors");
    save_safetensors(p, cut);
    REQUIRE(load_error(p, target) == p + ": missing tensor 'model.mid.attn.qkv.weight'");

    const float junk[2] = {1, 2};
    st.add("model.extra.weight", DType::F32, {2}, junk);
    const std::string q = dir.file("extra.safetensors");
    save_safetensors(q, st);
    REQUIRE_THAT(load_error(q, target), Catch::StartsWith(q + ": unexpected tensor 'model.extra.weight'"));

    AdamW opt2(target.named_parameters(), AdamWOptions());
    LoadOptions lo;
    lo.optimizer = &opt2;
    save_checkpoint(p, model, {});
    REQUIRE_THAT(load_error(p, target, lo), Catch::StartsWith(p + ": missing tensor 'optim.m."));
  }
  SECTION("NaN and inf") {
    SafeTensors st = load_safetensors(good);
    SafeTensors bad;
    bad.metadata = st.metadata;
    for (const auto& [name, t] : st.tensors()) {
      std::vector<uint8_t> b = t.bytes;
      if (name == "model.conv_out.bias") {
        const float nan = std::numeric_limits<float>::quiet_NaN();
        std::memcpy(b.data() + 4, &nan, 4);
      }
      bad.add(name, t.dtype, t.shape, b.data());
    }
    const std::string p = dir.file("nan.safetensors");
    const std::vector<uint8_t> bytes = safetensors_bytes(bad);  // save_safetensors refuses NaN
    write_file_atomic(p, bytes.data(), bytes.size());
    REQUIRE(load_error(p, target) ==
            p + ": tensor 'model.conv_out.bias' has a non-finite value (nan) at element 1");
  }
  SECTION("wrong config, wrong format") {
    UNetConfig other = kCfg;
    other.heads = 1;
    LoadOptions lo;
    lo.expected_config = config_json(other);
    REQUIRE(load_error(good, target, lo) == good + ": the checkpoint's config differs at '/heads': it has 2, expected 1");
    const SafeTensors parsed = parse_safetensors(bytes, "in-memory.ckpt");  // errors name the container's source
    REQUIRE_THROWS_WITH(load_checkpoint(parsed, target, lo), "in-memory.ckpt: the checkpoint's config differs at "
                                                             "'/heads': it has 2, expected 1");
    SafeTensors st = load_safetensors(good);
    st.metadata.erase("format");
    const std::string p = dir.file("noformat.safetensors");
    save_safetensors(p, st);
    REQUIRE_THAT(load_error(p, target), Catch::StartsWith(p + ": not a genudc checkpoint"));
    st.source = "in-memory.ckpt";
    REQUIRE_THROWS_WITH(checkpoint_metadata(st), Catch::StartsWith("in-memory.ckpt: not a genudc checkpoint"));
    const std::string q = dir.file("absent.safetensors");
    REQUIRE_THAT(load_error(q, target), Catch::StartsWith(q + ": "));
  }
  // Nothing was modified by a failed load.
  REQUIRE(target.named_parameters()[0].second.to_vector() == target_before);
  REQUIRE(model.named_parameters()[0].second.to_vector() == before);
}

TEST_CASE("AdamW state export/import and EMA swap", "[nn]") {
  Rng rng(8);
  Linear lin(LinearOptions(3, 2), rng);
  AdamW opt(lin.named_parameters(), AdamWOptions(0.1f));
  REQUIRE_THROWS_WITH(opt.load_state({{"m.weight", Tensor::zeros({2, 3})}}, 1), Catch::Contains("tensors, expected"));
  NamedTensors wrong = opt.state();
  wrong[0].second = Tensor::zeros({3, 2});
  REQUIRE_THROWS_WITH(opt.load_state(wrong, 1), Catch::Contains("m.weight"));

  Ema ema(lin, 0.5f);
  const std::vector<float> w0 = lin.weight.to_vector();
  lin.weight.fill_(1.0f);
  ema.update(lin);  // shadow = 0.5 w0 + 0.5
  {
    EmaScope scope(ema, lin);
    const std::vector<float> w = lin.weight.to_vector();
    for (size_t i = 0; i < w.size(); ++i) REQUIRE(w[i] == Approx(0.5f * w0[i] + 0.5f));
  }
  REQUIRE(lin.weight.to_vector() == std::vector<float>(6, 1.0f));
}
