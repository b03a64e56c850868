// `genudc bench tensor-ops [--threads T] [--repeats R] [--only NAME] [--json FILE]`: the memory-bound primitive ops
// (tensor/ops: element-wise with broadcasting, reductions, concat, resampling, softmax, losses) at
// model sizes, through the public Tensor API (no tape unless the case says fwd+bwd). Prints the
// median wall and CPU ms of R repeats, GB/s over the minimal streamed bytes (wall), and the CPU ms
// of the same work done by the scalar reference kernel (tensor/ops/*_ref.h; libm expf for exp and
// silu) on one thread, with the CPU-time ratio.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <functional>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "tensor/autograd.h"
#include "tensor/cpu.h"
#include "tensor/fileio.h"
#include "tensor/json_text.h"
#include "tensor/ops.h"
#include "tensor/ops/elementwise_ref.h"
#include "tensor/ops/softmax_ref.h"
#include "tensor/ops/reduce_ref.h"
#include "tensor/ops/resample_ref.h"
#include "tensor/rng.h"
#include "bench/timing.h"
#include "cli/command.h"

namespace genudc {
namespace {

using bench::Timing;

struct Options {
  int repeats = 7;
  std::string only, json;
};

struct Case {
  std::string name;
  double bytes = 0;             // minimal streamed bytes of one pass
  std::function<void()> op;     // the Tensor op
  std::function<void()> ref;    // the scalar reference doing the same work (may be empty)
};

// Median wall ms and median process CPU ms (all threads) of `repeats` runs after a warm-up. On a
// shared, oversubscribed machine the CPU time is the steadier figure for one thread.
Timing median_ms(const std::function<void()>& f, int repeats) {
  return bench::median_timing(repeats, bench::CpuClock::process, f);
}

std::vector<Case> make_cases(Rng& rng) {
  const Shape s{1, 64, 32, 32, 32};  // a U-Net / VAE activation: 2M floats, 8 MiB
  const double n = double(s.numel()), f = sizeof(float);
  const Tensor x = Tensor::normal(s, 0, 1, rng), x2 = Tensor::normal(s, 0, 1, rng);
  const Tensor bias = Tensor::normal({1, 64, 1, 1, 1}, 0, 1, rng), temb = Tensor::normal({1, 64, 1, 1, 1}, 0, 1, rng);
  const Tensor small = Tensor::normal({1, 64, 16, 16, 16}, 0, 1, rng);
  const Tensor rows = Tensor::normal({4096, 256}, 0, 1, rng);
  auto out = std::make_shared<std::vector<float>>(size_t(s.numel()));  // reference output buffer
  const Shape keep_c{1, 64, 1, 1, 1}, keep_all{1, 1, 1, 1, 1};
  std::vector<Case> cases;
  cases.push_back({"add same-shape", 3 * n * f, [=] { add(x, x2); }, [=] {
                     binary_fwd_ref<BinaryOp::add>(s, s, x.data(), s, x2.data(), out->data());
                   }});
  cases.push_back({"add bias (1,C,1,1,1)", 2 * n * f, [=] { add(x, bias); }, [=] {
                     binary_fwd_ref<BinaryOp::add>(s, s, x.data(), bias.shape(), bias.data(), out->data());
                   }});
  cases.push_back({"mul temb (N,C,1,1,1)", 2 * n * f, [=] { mul(x, temb); }, [=] {
                     binary_fwd_ref<BinaryOp::mul>(s, s, x.data(), temb.shape(), temb.data(), out->data());
                   }});
  cases.push_back({"scale", 2 * n * f, [=] { scale(x, 0.5f); }, {}});
  // the references of exp and silu call libm's expf (what the ops did before exp_fast)
  cases.push_back({"silu", 2 * n * f, [=] { silu(x); }, [=] {
                     const float* px = x.data();
                     for (int64_t i = 0; i < s.numel(); ++i) (*out)[size_t(i)] = px[i] / (1.0f + std::exp(-px[i]));
                   }});
  cases.push_back({"exp", 2 * n * f, [=] { exp(x); }, [=] {
                     const float* px = x.data();
                     for (int64_t i = 0; i < s.numel(); ++i) (*out)[size_t(i)] = std::exp(px[i]);
                   }});
  cases.push_back({"sum all", n * f, [=] { sum(x); }, [=] { sum_fwd_ref(s, keep_all, x.data(), out->data()); }});
  cases.push_back({"sum dims {0,2,3,4} (bias grad)", n * f, [=] { sum(x, {0, 2, 3, 4}); },
                   [=] { sum_fwd_ref(s, keep_c, x.data(), out->data()); }});
  cases.push_back({"sum dim 1 (over channels)", n * f * (1 + 1.0 / 64), [=] { sum(x, {1}); }, {}});
  cases.push_back({"concat dim 1 (skip)", 4 * n * f, [=] { concat({x, x2}, 1); }, {}});
  cases.push_back({"upsample_nearest2x 16^3->32^3", (n / 8 + n) * f, [=] { upsample_nearest2x(small); }, {}});
  cases.push_back({"avg_pool2x 32^3->16^3", (n + n / 8) * f, [=] { avg_pool2x(x); }, {}});
  cases.push_back({"softmax (4096, 256)", 2 * 4096 * 256 * f, [=] { softmax(rows); }, {}});
  cases.push_back({"mse_loss", 2 * n * f, [=] { mse_loss(x, x2); }, {}});
  // the DDPM noise of paper-64's diffusion at batch 16 (4M floats); the reference: one scalar Box-Muller in
  // double per value (Rng::normal), what Tensor::normal drew before the chunked fill
  const Shape noise{16, 64, 16, 16, 16};
  auto gen = std::make_shared<Rng>(3);
  auto noise_out = std::make_shared<std::vector<float>>(size_t(noise.numel()));
  cases.push_back({"normal (16,64,16^3)", double(noise.numel()) * f, [=] { Tensor::normal(noise, 0, 1, *gen); },
                   [=] {
                     for (float& v : *noise_out) v = gen->normal();
                   }});
  // forward + backward through the tape
  cases.push_back({"silu fwd+bwd", 5 * n * f, [=] {
                     Tensor xl = x.detach().set_requires_grad();
                     sum(silu(xl)).backward();
                   }, {}});
  cases.push_back({"add bias fwd+bwd", (2 + 3) * n * f, [=] {
                     Tensor bl = bias.detach().set_requires_grad();
                     mse_loss(add(x, bl), x2).backward();
                   }, {}});
  return cases;
}

void run(const Options& o) {
  Rng rng(1);
  std::vector<Case> cases = make_cases(rng);
  std::printf("genudc bench tensor-ops: %d threads, isa %s, median of %d\n", num_threads(), isa_name(best_isa()),
              o.repeats);
  std::printf("%-32s %9s %9s %8s %12s %8s\n", "op", "wall ms", "cpu ms", "GB/s", "ref cpu ms", "ratio");
  nlohmann::json records = nlohmann::json::array();
  for (const Case& c : cases) {
    if (!o.only.empty() && c.name.find(o.only) == std::string::npos) continue;
    const Timing t = median_ms(c.op, o.repeats);  // inputs are constants: no tape unless fwd+bwd
    Timing ref{0, 0};
    if (c.ref) {
      const int threads = num_threads();
      set_num_threads(1);
      ref = median_ms(c.ref, std::max(1, o.repeats / 2));
      set_num_threads(threads);
    }
    const double gbs = c.bytes / (t.wall_ms * 1e6);
    std::printf("%-32s %9.3f %9.3f %8.1f", c.name.c_str(), t.wall_ms, t.cpu_ms, gbs);
    if (c.ref)
      std::printf(" %12.3f %7.1fx\n", ref.cpu_ms, ref.cpu_ms / t.cpu_ms);
    else
      std::printf(" %12s %8s\n", "-", "-");
    nlohmann::json r = {{"op", c.name}, {"wall_ms", t.wall_ms}, {"cpu_ms", t.cpu_ms}, {"gbs", gbs},
                        {"threads", num_threads()}};
    if (c.ref) r["ref_cpu_ms"] = ref.cpu_ms, r["speedup_vs_ref_cpu"] = ref.cpu_ms / t.cpu_ms;
    records.push_back(r);
  }
  if (!o.json.empty()) write_file_atomic(o.json, json_text(records, 2) + "\n");
}

const CommandRegistrar reg("bench", "tensor-ops", "Memory-bound primitive ops (tensor/ops) vs their scalar references",
                           [](CLI::App& cmd) {
                             auto o = std::make_shared<Options>();
                             add_threads_option(cmd);
                             cmd.add_option("--repeats", o->repeats, "Timed repeats (median)")->check(CLI::PositiveNumber);
                             cmd.add_option("--only", o->only, "Run only the cases whose name contains this");
                             cmd.add_option("--json", o->json, "Write the records to this JSON file");
                             cmd.callback([o] { run(*o); });
                           });

}  // namespace
}  // namespace genudc
