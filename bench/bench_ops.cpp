// `genudc bench ops [--threads T] [--only NAME [--exact]] [--list] [--repeats R] [--json FILE] [--load K] [--precision P] [--split]`: the kernel shapes of
// the models that docs/kernels.md states its speed targets for (conv3d, upsample + conv, attention,
// GroupNorm, GEMM; the list is bench/op_shapes.h, which the kernel tests check shape by shape), forward
// and forward+backward, median of R repeats after a warm-up. Prints ms, GFLOP/s and % of the FMA peak measured at start; GroupNorm also in GB/s against
// the measured copy bandwidth. --load K repeats each pass beside K competing busy loops (bench/busy_load.h)
// and prints the slowdown against the quiet pass. --precision bf16 times the conv3d, attention and GEMM cases in fp32
// and in bf16 (AVX512-BF16), the two alternating repeat by repeat, and prints the bf16 / fp32 speed ratio.
// bench/torch_compare.py runs the same shapes in PyTorch.
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <functional>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "bench/busy_load.h"
#include "bench/op_shapes.h"
#include "bench/timing.h"
#include "cli/command.h"
#include "tensor/cpu.h"
#include "tensor/fileio.h"
#include "tensor/json_text.h"
#include "tensor/kernels/attention.h"
#include "tensor/kernels/bf16.h"
#include "tensor/kernels/conv3d.h"
#include "tensor/kernels/fma_peak.h"
#include "tensor/kernels/gemm.h"
#include "tensor/kernels/group_norm.h"
#include "tensor/progress.h"
#include "tensor/rng.h"
#include "tensor/tensor.h"

namespace genudc {
namespace {

struct BenchOptions {
  std::string only, json;
  int repeats = 5;
  int load = 0;                // competing busy loops for the second measurement of each pass
  std::string clock = "wall";  // or "cpu": this thread's CPU time (1 thread only)
  std::string precision = "fp32";  // or "bf16": the conv3d, attention and GEMM cases in fp32 and bf16, side by side
  bool split = false;              // conv3d: also time backward-data and backward-weights alone
  bool exact = false;              // --only names one case exactly (bench/torch_compare.py runs them one by one)
  bool list = false;               // print the selected case names and exit
};

// One benchmark case: a name, its JSON fields, and the work of each pass.
struct Case {
  std::string name;           // e.g. "conv3d_64-64_32^3"
  nlohmann::json fields;      // op and shape fields of the JSON record
  double flops_fwd = 0, flops_fwdbwd = 0;  // useful FLOPs per pass
  double bytes_fwd = 0, bytes_fwdbwd = 0;  // minimal streamed bytes (memory-bound ops), else 0
  std::function<void()> fwd, fwdbwd;
  std::function<void()> fwd_bf16, fwdbwd_bf16;  // the same passes in bf16 (conv3d and GEMM cases only)
  std::function<void()> bwd_data, bwd_weights;  // --split: conv3d's two backward kernels alone (fp32)
  std::function<void()> bwd_data_bf16, bwd_weights_bf16;  // the same in bf16
};

Tensor random_tensor(int64_t n, Rng& rng) { return Tensor::uniform(Shape{n}, -1.f, 1.f, rng); }

double median_ms(const std::function<void()>& f, int repeats, bool cpu_clock) {
  const bench::Timing t = bench::median_timing(repeats, bench::CpuClock::thread, f);
  return cpu_clock ? t.cpu_ms : t.wall_ms;
}

// conv3d forward; forward+backward = forward, backward-data (skipped for the Cin = 3 input layer,
// whose input never needs a gradient) and backward-weights with bias. Backward-data and backward-weights
// are the training op's entry points (ops/conv3d.cpp conv3d_backward_data, conv3d_backward_weights):
// conv3d_bwd_data_overwrite into a fresh gx and conv3d_bwd_weights(..., overwrite) into a fresh gw (from
// the caching allocator, as there), which they write without reading; PyTorch's also writes fresh ones. The
// pointwise shapes conv3d_bwd_pointwise_takes run both in that one pass, as the op does (--split: still apart).
Case conv_case(const std::string& name, Conv3dShape s, Rng& rng) {
  const int64_t nx = int64_t(s.N) * s.Cin * s.D * s.H * s.W, nw = int64_t(s.Cout) * s.Cin * s.K * s.K * s.K;
  const int64_t ny = int64_t(s.N) * s.Cout * s.OD() * s.OH() * s.OW();
  Tensor x = random_tensor(nx, rng), w = random_tensor(nw, rng), b = random_tensor(s.Cout, rng);
  Tensor gy = random_tensor(ny, rng), y = Tensor::empty(Shape{ny});
  Tensor gb = Tensor::zeros(Shape{s.Cout});
  const bool data_grad = s.Cin > 3;
  Case c;
  c.name = name;
  c.fields = {{"op", "conv3d"}, {"n", s.N}, {"cin", s.Cin}, {"cout", s.Cout}, {"d", s.D}, {"h", s.H},
              {"w", s.W}, {"k", s.K}, {"stride", s.stride}};
  c.flops_fwd = s.flops();
  c.flops_fwdbwd = s.flops() * (data_grad ? 3 : 2);
  auto fwd = [=](Precision prec) {
    return [=]() mutable { conv3d_fwd(s, x.data(), w.data(), b.data(), y.data(), prec); };
  };
  auto fwdbwd = [=](Precision prec) {
    return [=]() mutable {
      conv3d_fwd(s, x.data(), w.data(), b.data(), y.data(), prec);
      if (data_grad && conv3d_bwd_pointwise_takes(s, prec))
        return conv3d_bwd_pointwise(s, x.data(), gy.data(), w.data(), Tensor::empty(Shape{nx}).data(), true,
                                    Tensor::empty(Shape{nw}).data(), gb.data(), prec);
      if (data_grad) conv3d_bwd_data_overwrite(s, gy.data(), w.data(), Tensor::empty(Shape{nx}).data(), prec);
      conv3d_bwd_weights(s, x.data(), gy.data(), Tensor::empty(Shape{nw}).data(), gb.data(), prec, true);
    };
  };
  c.fwd = fwd(Precision::fp32), c.fwdbwd = fwdbwd(Precision::fp32);
  c.fwd_bf16 = fwd(Precision::bf16), c.fwdbwd_bf16 = fwdbwd(Precision::bf16);
  auto bwd_data = [=](Precision prec) {
    return [=]() mutable { conv3d_bwd_data_overwrite(s, gy.data(), w.data(), Tensor::empty(Shape{nx}).data(), prec); };
  };
  auto bwd_weights = [=](Precision prec) {
    return [=]() mutable {
      conv3d_bwd_weights(s, x.data(), gy.data(), Tensor::empty(Shape{nw}).data(), gb.data(), prec, true);
    };
  };
  if (data_grad) c.bwd_data = bwd_data(Precision::fp32), c.bwd_data_bf16 = bwd_data(Precision::bf16);
  c.bwd_weights = bwd_weights(Precision::fp32), c.bwd_weights_bf16 = bwd_weights(Precision::bf16);
  return c;
}

// Nearest up x2 (C, D, H, W) -> (C, 2D, 2H, 2W) and its backward (sum over each 2x2x2 block).
void upsample2x(const float* x, int C, int D, int H, int W, float* y) {
#pragma omp parallel for collapse(2) schedule(static)
  for (int c = 0; c < C; ++c)
    for (int z = 0; z < 2 * D; ++z)
      for (int yy = 0; yy < 2 * H; ++yy)
        for (int xx = 0; xx < 2 * W; ++xx)
          y[((int64_t(c) * 2 * D + z) * 2 * H + yy) * 2 * W + xx] = x[((int64_t(c) * D + z / 2) * H + yy / 2) * W + xx / 2];
}
void upsample2x_bwd(const float* gy, int C, int D, int H, int W, float* gx) {
#pragma omp parallel for collapse(2) schedule(static)
  for (int c = 0; c < C; ++c)
    for (int z = 0; z < D; ++z)
      for (int yy = 0; yy < H; ++yy)
        for (int xx = 0; xx < W; ++xx) {
          float acc = 0.f;
          for (int e = 0; e < 8; ++e)
            acc += gy[((int64_t(c) * 2 * D + 2 * z + (e >> 2)) * 2 * H + 2 * yy + ((e >> 1) & 1)) * 2 * W + 2 * xx + (e & 1)];
          gx[((int64_t(c) * D + z) * H + yy) * W + xx] += acc;
        }
}

Case upconv_case(const std::string& name, const Conv3dShape& s, Rng& rng) {
  const int C = s.Cin, D = s.D / 2;  // (C, D, D, D) upsampled to the conv's (C, 2D, 2D, 2D)
  Case c = conv_case(name, s, rng);
  const int64_t nsmall = int64_t(C) * D * D * D, nbig = nsmall * 8, nw = int64_t(C) * C * 27;
  Tensor xs = random_tensor(nsmall, rng), xb = Tensor::empty(Shape{nbig}), w = random_tensor(nw, rng);
  Tensor b = random_tensor(C, rng), y = Tensor::empty(Shape{nbig}), gy = random_tensor(nbig, rng);
  Tensor gxs = Tensor::zeros(Shape{nsmall}), gw = Tensor::zeros(Shape{nw});
  Tensor gb = Tensor::zeros(Shape{C});
  c.fields = {{"op", "upsample_conv3d"}, {"n", 1}, {"cin", C}, {"cout", C}, {"d", D}, {"h", D}, {"w", D},
              {"k", 3}, {"stride", 1}};
  c.fwd_bf16 = c.fwdbwd_bf16 = nullptr;  // no bf16 variant of the upsampling
  c.bwd_data = c.bwd_weights = c.bwd_data_bf16 = c.bwd_weights_bf16 = nullptr;
  c.fwd = [=]() mutable {
    upsample2x(xs.data(), C, D, D, D, xb.data());
    conv3d_fwd(s, xb.data(), w.data(), b.data(), y.data());
  };
  c.fwdbwd = [=]() mutable {
    upsample2x(xs.data(), C, D, D, D, xb.data());
    conv3d_fwd(s, xb.data(), w.data(), b.data(), y.data());
    Tensor gxb = Tensor::empty(Shape{nbig});
    conv3d_bwd_data_overwrite(s, gy.data(), w.data(), gxb.data());
    conv3d_bwd_weights(s, xb.data(), gy.data(), gw.data(), gb.data());
    upsample2x_bwd(gxb.data(), C, D, D, D, gxs.data());
  };
  return c;
}

Case attention_case(const std::string& name, const AttentionShape& s, Rng& rng) {
  const int T = s.T, C = s.Dh;
  const int64_t n = int64_t(s.B) * C * T;
  Tensor q = random_tensor(n, rng), k = random_tensor(n, rng), v = random_tensor(n, rng), go = random_tensor(n, rng);
  Tensor o = Tensor::empty(Shape{n}), lse = Tensor::empty(Shape{int64_t(s.B) * T});
  Tensor gq = Tensor::zeros(Shape{n}), gk = Tensor::zeros(Shape{n}), gv = Tensor::zeros(Shape{n});
  Case c;
  c.name = name;
  c.fields = {{"op", "attention"}, {"n", s.B}, {"tokens", T}, {"c", C}};
  c.flops_fwd = s.flops_fwd();
  c.flops_fwdbwd = 3 * s.flops_fwd();  // backward: dV, dP, dQ, dK (the score recompute is not counted)
  auto fwd = [=](Precision prec) {
    return [=]() mutable { attention_fwd(s, q.data(), k.data(), v.data(), o.data(), lse.data(), prec); };
  };
  auto fwdbwd = [=](Precision prec) {
    return [=]() mutable {
      attention_fwd(s, q.data(), k.data(), v.data(), o.data(), lse.data(), prec);
      attention_bwd(s, q.data(), k.data(), v.data(), o.data(), lse.data(), go.data(), gq.data(), gk.data(), gv.data(),
                    prec);
    };
  };
  c.fwd = fwd(Precision::fp32), c.fwdbwd = fwdbwd(Precision::fp32);
  c.fwd_bf16 = fwd(Precision::bf16), c.fwdbwd_bf16 = fwdbwd(Precision::bf16);
  return c;
}

Case group_norm_case(const std::string& name, const GroupNormShape& s, Rng& rng) {
  const int side = int(std::lround(std::cbrt(double(s.S))));  // S = side^3
  const int64_t n = int64_t(s.C) * s.S;
  Tensor x = random_tensor(n, rng), gamma = random_tensor(s.C, rng), beta = random_tensor(s.C, rng);
  Tensor y = Tensor::empty(Shape{n}), gy = random_tensor(n, rng), gx = Tensor::zeros(Shape{n});
  Tensor mean = Tensor::empty(Shape{s.G}), rstd = Tensor::empty(Shape{s.G});
  Tensor gg = Tensor::zeros(Shape{s.C}), gbe = Tensor::zeros(Shape{s.C});
  Case c;
  c.name = name;
  c.fields = {{"op", s.silu ? "group_norm_silu" : "group_norm"}, {"n", s.N}, {"c", s.C}, {"groups", s.G},
              {"d", side}, {"h", side}, {"w", side}};
  c.bytes_fwd = 8.0 * n;      // read x, write y
  c.bytes_fwdbwd = 28.0 * n;  // + backward: read x, gy twice (statistics, then gx), write gx
  c.fwd = [=]() mutable {
    group_norm_fwd(s, x.data(), gamma.data(), beta.data(), y.data(), mean.data(), rstd.data());
  };
  c.fwdbwd = [=]() mutable {
    group_norm_fwd(s, x.data(), gamma.data(), beta.data(), y.data(), mean.data(), rstd.data());
    group_norm_bwd(s, x.data(), gamma.data(), beta.data(), mean.data(), rstd.data(), gy.data(), gx.data(),
                   gg.data(), gbe.data());
  };
  return c;
}

Case gemm_case(const std::string& name, const GemmShape& g, Rng& rng) {
  const int M = g.M, N = g.N, K = g.K;
  Tensor a = random_tensor(int64_t(M) * K, rng), b = random_tensor(int64_t(K) * N, rng);
  Tensor cm = Tensor::empty(Shape{int64_t(M) * N});
  Tensor gc = random_tensor(int64_t(M) * N, rng), ga = Tensor::zeros(Shape{int64_t(M) * K}), gb = Tensor::zeros(Shape{int64_t(K) * N});
  Case c;
  c.name = name;
  c.fields = {{"op", "gemm"}, {"m", M}, {"n", N}, {"k", K}};
  c.flops_fwd = g.flops();
  c.flops_fwdbwd = 3 * g.flops();
  auto fwd = [=](Precision prec) {
    return [=]() mutable { gemm(false, false, M, N, K, 1.f, a.data(), K, b.data(), N, 0.f, cm.data(), N, prec); };
  };
  auto fwdbwd = [=](Precision prec) {
    return [=]() mutable {
      gemm(false, false, M, N, K, 1.f, a.data(), K, b.data(), N, 0.f, cm.data(), N, prec);
      gemm(false, true, M, K, N, 1.f, gc.data(), N, b.data(), N, 1.f, ga.data(), K, prec);  // gA += gC B^T
      gemm(true, false, K, N, M, 1.f, a.data(), K, gc.data(), N, 1.f, gb.data(), N, prec);  // gB += A^T gC
    };
  };
  c.fwd = fwd(Precision::fp32), c.fwdbwd = fwdbwd(Precision::fp32);
  c.fwd_bf16 = fwd(Precision::bf16), c.fwdbwd_bf16 = fwdbwd(Precision::bf16);
  return c;
}

// One timed pass of a case: forward, forward+backward, and with --split conv3d's backward-data
// ("bwdd", not for the Cin = 3 layer) and backward-weights with bias ("bwdw") alone.
struct Pass {
  const char* name;
  std::function<void()> run;
  double flops, bytes;
};
std::vector<Pass> passes_of(const Case& c, bool split) {
  std::vector<Pass> v = {{"fwd", c.fwd, c.flops_fwd, c.bytes_fwd}, {"fwdbwd", c.fwdbwd, c.flops_fwdbwd, c.bytes_fwdbwd}};
  if (split && c.bwd_data) v.push_back({"bwdd", c.bwd_data, c.flops_fwd, 0});
  if (split && c.bwd_weights) v.push_back({"bwdw", c.bwd_weights, c.flops_fwd, 0});
  return v;
}

// Every case of bench/op_shapes.h, built lazily (each allocates its tensors only when selected).
std::vector<std::pair<std::string, std::function<Case(Rng&)>>> all_cases() {
  std::vector<std::pair<std::string, std::function<Case(Rng&)>>> v;
  for (const ConvCase& c : bench_conv3d_shapes())
    v.push_back({c.name, [c](Rng& rng) { return c.upsampled ? upconv_case(c.name, c.shape, rng) : conv_case(c.name, c.shape, rng); }});
  for (const auto& a : bench_attention_shapes())
    v.push_back({a.name, [a](Rng& rng) { return attention_case(a.name, a.shape, rng); }});
  for (const auto& g : bench_group_norm_shapes())
    v.push_back({g.name, [g](Rng& rng) { return group_norm_case(g.name, g.shape, rng); }});
  for (const auto& g : bench_gemm_shapes())
    v.push_back({g.name, [g](Rng& rng) { return gemm_case(g.name, g.shape, rng); }});
  return v;
}

// Medians of a and b timed alternately, one run each per repeat, after one warm-up of each: on a
// shared machine both see the same load.
std::pair<double, double> paired_median_ms(const std::function<void()>& a, const std::function<void()>& b, int repeats,
                                           bool cpu_clock) {
  a(), b();
  std::vector<double> ta, tb;
  for (int r = 0; r < repeats; ++r) {
    const bench::Timing x = bench::median_timing(1, bench::CpuClock::thread, a, false);
    const bench::Timing y = bench::median_timing(1, bench::CpuClock::thread, b, false);
    ta.push_back(cpu_clock ? x.cpu_ms : x.wall_ms), tb.push_back(cpu_clock ? y.cpu_ms : y.wall_ms);
  }
  std::sort(ta.begin(), ta.end()), std::sort(tb.begin(), tb.end());
  return {ta[ta.size() / 2], tb[tb.size() / 2]};
}

// --precision bf16: every selected case with a bf16 variant, fp32 and bf16 side by side.
void run_bf16_rows(const BenchOptions& opt, const std::vector<std::pair<std::string, std::function<Case(Rng&)>>>& cases,
                   const std::function<bool(const std::string&)>& selected, double bf16_peak, nlohmann::json& records) {
  std::printf("%-30s %-7s %10s %10s %10s %10s %10s %11s\n", "case", "pass", "fp32 ms", "bf16 ms", "fp32 GF/s", "bf16 GF/s",
              "bf16/fp32", "% bf16 peak");
  Rng rng(1234);
  Progress progress("bench ops bf16", std::count_if(cases.begin(), cases.end(), [&](const auto& c) { return selected(c.first); }));
  for (const auto& [name, build] : cases) {
    if (!selected(name)) continue;
    progress.set_status(name);
    const Case c = build(rng);
    struct Bf16Pass {
      const char* name;
      std::function<void()> fp32, bf16;
      double flops;
    };
    std::vector<Bf16Pass> passes = {{"fwd", c.fwd, c.fwd_bf16, c.flops_fwd}, {"fwdbwd", c.fwdbwd, c.fwdbwd_bf16, c.flops_fwdbwd}};
    if (opt.split) passes.push_back({"bwdd", c.bwd_data, c.bwd_data_bf16, c.flops_fwd});
    if (opt.split) passes.push_back({"bwdw", c.bwd_weights, c.bwd_weights_bf16, c.flops_fwd});
    for (const Bf16Pass& pass : passes) {
      if (!pass.bf16) continue;
      const auto [ms32, ms16] = paired_median_ms(pass.fp32, pass.bf16, opt.repeats, opt.clock == "cpu");
      const double flops = pass.flops;
      nlohmann::json r = c.fields;
      r["pass"] = pass.name;
      r["threads"] = num_threads(), r["precision"] = "bf16", r["ms"] = ms16, r["gflops"] = flops / (ms16 * 1e6);
      r["fp32_ms"] = ms32, r["speedup"] = ms32 / ms16, r["case"] = c.name;
      std::printf("%-30s %-7s %10.3f %10.3f %10.1f %10.1f %9.2fx %10.1f%%\n", c.name.c_str(), pass.name,
                  ms32, ms16, flops / (ms32 * 1e6), flops / (ms16 * 1e6), ms32 / ms16,
                  100 * flops / (ms16 * 1e6) / bf16_peak);
      std::fflush(stdout);
      records.push_back(r);
    }
    progress.tick();
  }
  progress.finish();
}

void run_bench_ops(const BenchOptions& opt) {
  const int threads = num_threads();
  const Isa isa = best_isa();
  const bool cpu_clock = opt.clock == "cpu";
  if (cpu_clock && threads != 1) throw std::invalid_argument("--clock cpu needs --threads 1");
  if (opt.precision == "bf16" && !has_avx512_bf16())
    throw std::invalid_argument("--precision bf16: this CPU has no AVX512-BF16 (or GENUDC_ISA=avx2 is set)");
  if (opt.precision == "bf16" && opt.load > 0) throw std::invalid_argument("--precision bf16 does not take --load");
  const auto cases = all_cases();
  auto selected = [&opt](const std::string& name) {
    return opt.only.empty() || (opt.exact ? name == opt.only : name.find(opt.only) != std::string::npos);
  };
  if (std::none_of(cases.begin(), cases.end(), [&](const auto& c) { return selected(c.first); }))
    throw std::invalid_argument("--only " + opt.only + ": no benchmark case matches");
  if (opt.list) {
    for (const auto& c : cases)
      if (selected(c.first)) std::printf("%s\n", c.first.c_str());
    return;
  }
  const double peak = measure_fma_peak_gflops(isa, threads, cpu_clock), bw = measure_copy_bandwidth_gbs(threads, cpu_clock);
  const double round_trip = measure_core_round_trip_ns();  // the machine's state (tensor/kernels/fma_peak.h)
  std::printf("genudc bench ops: isa=%s threads=%d clock=%s  FMA peak %.0f GFLOP/s  copy bandwidth %.1f GB/s  "
              "core round trip %.0f ns  (median of %d after a warm-up)\n",
              isa_name(isa), threads, opt.clock.c_str(), peak, bw, round_trip, opt.repeats);
  std::printf("conv3d backward-data (in fwdbwd, bwdd): conv3d_bwd_data_overwrite, the training op's entry point "
              "(a fresh gx, written, not read)\n");
  if (opt.precision == "bf16") {
    const double bf16_peak = measure_bf16_peak_gflops(threads, cpu_clock);
    std::printf("precision bf16: AVX512-BF16 vdpbf16ps, bf16 operands, fp32 accumulation and output; "
                "bf16 peak %.0f GFLOP/s\n", bf16_peak);
    nlohmann::json records = nlohmann::json::array();
    run_bf16_rows(opt, cases, selected, bf16_peak, records);
    if (!opt.json.empty()) write_file_atomic(opt.json, json_text(records, 1) + "\n");
    return;
  }
  std::printf("%-30s %-7s %10s %10s %8s", "case", "pass", "ms", "GFLOP/s", "% peak");
  if (opt.load > 0) std::printf("  %10s %8s", ("ms load " + std::to_string(opt.load)).c_str(), "slowdown");
  std::printf("\n");
  Rng rng(1234);
  nlohmann::json records = nlohmann::json::array();
  Progress progress("bench ops", std::count_if(cases.begin(), cases.end(), [&](const auto& c) { return selected(c.first); }));
  for (const auto& [name, build] : cases) {
    if (!selected(name)) continue;
    progress.set_status(name);
    const Case c = build(rng);
    for (const Pass& pass : passes_of(c, opt.split)) {
      const double ms = median_ms(pass.run, opt.repeats, cpu_clock);
      const double flops = pass.flops, bytes = pass.bytes;
      const double gflops = flops / (ms * 1e6);
      nlohmann::json r = c.fields;
      r["pass"] = pass.name;
      r["case"] = c.name;
      r["threads"] = threads;
      r["ms"] = ms;
      r["gflops"] = gflops;
      char perf[96];
      if (bytes > 0) {
        const double gbs = bytes / (ms * 1e6);
        r["gbs"] = gbs;
        std::snprintf(perf, sizeof perf, "%10s %7.0f%% of copy bandwidth (%.1f GB/s)", "-", 100 * gbs / bw, gbs);
      } else {
        std::snprintf(perf, sizeof perf, "%10.1f %7.1f%%", gflops, 100 * gflops / peak);
      }
      char loaded[48] = "";
      if (opt.load > 0) {
        const bench::BusyLoad load(opt.load);
        const double ms_load = median_ms(pass.run, opt.repeats, cpu_clock);
        r["load"] = opt.load;
        r["ms_load"] = ms_load;
        std::snprintf(loaded, sizeof loaded, "  %10.3f %7.2fx", ms_load, ms_load / ms);
      }
      std::printf("%-30s %-7s %10.3f %s%s\n", c.name.c_str(), pass.name, ms, perf, loaded);
      std::fflush(stdout);
      records.push_back(r);
    }
    progress.tick();
  }
  progress.finish();
  if (!opt.json.empty()) write_file_atomic(opt.json, json_text(records, 1) + "\n");
}

CommandRegistrar reg("bench", "ops", "Kernel benchmarks (conv3d, attention, GroupNorm, GEMM) vs the FMA peak",
                     [](CLI::App& cmd) {
                       auto opt = std::make_shared<BenchOptions>();
                       add_threads_option(cmd);
                       cmd.add_option("--only", opt->only, "Run only the cases whose name contains this");
                       cmd.add_flag("--exact", opt->exact, "--only is a whole case name (not a part of names)");
                       cmd.add_flag("--list", opt->list, "Print the names of the selected cases, one a line, and exit");
                       cmd.add_option("--repeats", opt->repeats, "Timed repeats per pass (median)")
                           ->check(CLI::Range(1, 1000));
                       cmd.add_option("--json", opt->json, "Write the records as JSON to this file");
                       cmd.add_option("--load", opt->load,
                                      "Also time each pass beside K competing busy loops; print the slowdown")
                           ->check(CLI::Range(0, 64));
                       cmd.add_option("--clock", opt->clock,
                                      "wall, or cpu: the thread's CPU time (needs --threads 1; robust on a busy machine)")
                           ->check(CLI::IsMember({"wall", "cpu"}));
                       cmd.add_flag("--split", opt->split,
                                    "conv3d: also time backward-data (bwdd) and backward-weights (bwdw) alone (fp32)");
                       cmd.add_option("--precision", opt->precision,
                                      "fp32, or bf16: the conv3d and GEMM cases in fp32 and bf16 side by side (AVX512-BF16)")
                           ->check(CLI::IsMember({"fp32", "bf16"}));
                       cmd.callback([opt] { run_bench_ops(*opt); });
                     });

}  // namespace
}  // namespace genudc
