// The operand precision of the products (conv3d, matmul / linear, attention) and the process-wide
// choice the ops read (`genudc train|sample --precision`, docs/training.md "bf16 mixed precision").
// bf16 is mixed precision: the ops round their operands to bf16 inside the kernels and accumulate and
// write fp32; tensors, master weights, AdamW, the EMA and checkpoints stay fp32.
#pragma once
#include <string>

namespace genudc {

// fp32: fp32 operands. bf16: operands rounded to bf16 (round to nearest even), products accumulated
// and written in fp32; runs only where has_avx512_bf16() (kernels/bf16.h), fp32 elsewhere.
enum class Precision { fp32, bf16 };

const char* precision_name(Precision p);  // "fp32" | "bf16"
// "fp32" | "bf16" -> Precision; std::invalid_argument naming the value otherwise.
Precision parse_precision(const std::string& name);

// What the ops pass to the kernels from now on (default fp32). An op records the precision of its
// forward and runs its backward in the same one. Asking for bf16 where the CPU lacks AVX512-BF16 (or
// under GENUDC_ISA=avx2) sets fp32 and prints one info line on stderr (once per process). Returns the
// precision that was set.
Precision set_compute_precision(Precision requested);
Precision compute_precision();

// Sets a precision for one scope and restores the previous one (tests, benchmarks).
class PrecisionScope {
 public:
  explicit PrecisionScope(Precision p) : saved_(compute_precision()) { set_compute_precision(p); }
  ~PrecisionScope() { set_compute_precision(saved_); }
  PrecisionScope(const PrecisionScope&) = delete;
  PrecisionScope& operator=(const PrecisionScope&) = delete;

 private:
  Precision saved_;
};

}  // namespace genudc
