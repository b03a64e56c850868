#include "tensor/precision.h"

#include <atomic>
#include <cstdio>
#include <stdexcept>

#include "tensor/kernels/bf16.h"

namespace genudc {

namespace {
std::atomic<Precision> g_precision{Precision::fp32};
std::atomic<bool> g_fallback_said{false};
}  // namespace

const char* precision_name(Precision p) { return p == Precision::bf16 ? "bf16" : "fp32"; }

Precision parse_precision(const std::string& name) {
  if (name == "fp32") return Precision::fp32;
  if (name == "bf16") return Precision::bf16;
  throw std::invalid_argument("precision '" + name + "': expected \"fp32\" or \"bf16\"");
}

Precision set_compute_precision(Precision requested) {
  Precision p = requested;
  if (p == Precision::bf16 && !has_avx512_bf16()) {
    p = Precision::fp32;
    if (!g_fallback_said.exchange(true))
      std::fprintf(stderr, "info: precision bf16: this CPU has no AVX512-BF16 (or GENUDC_ISA=avx2 is set); running fp32\n");
  }
  g_precision.store(p);
  return p;
}

Precision compute_precision() { return g_precision.load(); }

}  // namespace genudc
