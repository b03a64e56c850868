// The model of the checkpoint target and of its seeds (fuzz_seeds_nn): the parameters of an
// nn::Linear(3, 2), "weight" (2, 3) and "bias" (2), without nn::Linear itself, whose forward would
// pull the whole tensor engine (ops, kernels) into the small fuzz build.
#pragma once
#include "nn/module.h"
#include "tensor/rng.h"

namespace genudc_fuzz {

struct TinyModel : genudc::nn::Module {
  explicit TinyModel(genudc::Rng& rng) {
    register_parameter("weight", genudc::Tensor::uniform({2, 3}, -1, 1, rng));
    register_parameter("bias", genudc::Tensor::uniform({2}, -1, 1, rng));
  }
};

}  // namespace genudc_fuzz
