// The kernel shapes of genudc's models, in one list: `genudc bench ops` measures them
// (bench/bench_ops.cpp) and the kernel tests check every one against the scalar reference
// (tests/test_kernels_*.cpp, "every benchmarked shape"), so a benchmarked shape is always a tested
// shape. Add a shape here and both pick it up.
//
// The tests run GEMM and GroupNorm at full size (the reference takes milliseconds). conv3d and
// attention at full size would keep the reference busy for minutes, so they run at a test size that
// keeps everything the SIMD paths branch on and shrinks only what they loop over:
//   conv3d:    N (up to 2), Cin, Cout (channel blocks and tails), K, stride, pad kept; D and H cut to
//              3 (stride 1) or 4 / 5 (stride 2, same parity); W to one 16-wide output tile per stride
//              step plus the same remainder.
//   attention: B, channels and scale kept; tokens cut to two query/key blocks plus the same tail.
#pragma once
#include <algorithm>
#include <cmath>
#include <vector>

#include "tensor/kernels/attention.h"
#include "tensor/kernels/attention_plan.h"
#include "tensor/kernels/conv3d.h"
#include "tensor/kernels/group_norm.h"

namespace genudc {

template <class Shape>
struct NamedShape {
  const char* name;  // the case name of `genudc bench ops` (and of its --only)
  Shape shape;
};

// C (M, N) = A (M, K) B (K, N), row-major, no transposes (a linear layer over M tokens).
struct GemmShape {
  int M, N, K;
  double flops() const { return 2.0 * M * N * K; }
};

// `upsampled`: the decoder's up block, nearest 2x upsampling of (N, Cin, D/2, H/2, W/2) followed by
// this conv3d (which is what the tests check; the upsampling is plain copying).
struct ConvCase {
  const char* name;
  Conv3dShape shape;
  bool upsampled;
};

inline const std::vector<ConvCase>& bench_conv3d_shapes() {
  static const std::vector<ConvCase> v = {
      {"conv3d_64-64_32^3", {1, 64, 64, 32, 32, 32, 3, 1, 1}, false},
      {"conv3d_32-32_64^3", {1, 32, 32, 64, 64, 64, 3, 1, 1}, false},
      {"conv3d_3-32_64^3", {1, 3, 32, 64, 64, 64, 3, 1, 1}, false},
      {"conv3d_64-64_8^3", {1, 64, 64, 8, 8, 8, 3, 1, 1}, false},
      {"conv3d_64-64_16^3", {1, 64, 64, 16, 16, 16, 3, 1, 1}, false},
      {"conv3d_s2_64-64_32^3", {1, 64, 64, 32, 32, 32, 3, 2, 1}, false},
      {"conv3d_128-128_16^3_n4", {4, 128, 128, 16, 16, 16, 3, 1, 1}, false},
      {"conv3d_k1_128-64_16^3", {1, 128, 64, 16, 16, 16, 1, 1, 0}, false},
      {"conv3d_64-64_4^3_n8", {8, 64, 64, 4, 4, 4, 3, 1, 1}, false},  // the diffusion U-Net's inner latent level
      {"upsample_conv3d_64-64_16^3", {1, 64, 64, 32, 32, 32, 3, 1, 1}, true},
      // the tiny-32 preset's convs at its batches (VAE and refiner 4, diffusion 8): 16 channels at 32^3
      // (one AVX-512 block of outputs), 32 at 16^3 and 8^3, the 16 <-> 32 transitions, the 16 -> 3 output
      {"conv3d_16-16_32^3_n4", {4, 16, 16, 32, 32, 32, 3, 1, 1}, false},
      {"conv3d_s2_16-16_32^3_n4", {4, 16, 16, 32, 32, 32, 3, 2, 1}, false},
      {"conv3d_32-16_32^3_n4", {4, 32, 16, 32, 32, 32, 3, 1, 1}, false},
      {"conv3d_16-3_32^3_n4", {4, 16, 3, 32, 32, 32, 3, 1, 1}, false},
      {"conv3d_3-16_32^3_n4", {4, 3, 16, 32, 32, 32, 3, 1, 1}, false},  // session 16: the VAE's and refiner's input conv
      {"conv3d_16-32_16^3_n4", {4, 16, 32, 16, 16, 16, 3, 1, 1}, false},
      {"conv3d_32-32_16^3_n4", {4, 32, 32, 16, 16, 16, 3, 1, 1}, false},
      {"conv3d_32-32_8^3_n4", {4, 32, 32, 8, 8, 8, 3, 1, 1}, false},
      {"conv3d_32-32_8^3_n8", {8, 32, 32, 8, 8, 8, 3, 1, 1}, false},
      // the paper-64 diffusion U-Net's levels at its batch 16: 64 channels at 16^3, 128 at 8^3, 256 at 4^3
      {"conv3d_64-64_16^3_n16", {16, 64, 64, 16, 16, 16, 3, 1, 1}, false},
      {"conv3d_128-128_8^3_n16", {16, 128, 128, 8, 8, 8, 3, 1, 1}, false},
      // session 16: the paper-64 diffusion U-Net's largest k3 convs at batch 16 (decoder 16^3, after the 2x upsampling)
      {"conv3d_128-128_16^3_n16", {16, 128, 128, 16, 16, 16, 3, 1, 1}, false},
      {"conv3d_128-64_16^3_n16", {16, 128, 64, 16, 16, 16, 3, 1, 1}, false},
      {"conv3d_256-256_4^3_n16", {16, 256, 256, 4, 4, 4, 3, 1, 1}, false},
      // session 9, the layers outside the big 3^3 convs: the paper-64 refiner's input, output, stride-2
      // and 1x1 skip convs at batch 1, the tiny-32 refiner's skip and the diffusion U-Net's latent 1x1s
      {"conv3d_32-3_64^3", {1, 32, 3, 64, 64, 64, 3, 1, 1}, false},
      {"conv3d_s2_32-32_64^3", {1, 32, 32, 64, 64, 64, 3, 2, 1}, false},
      {"conv3d_s2_128-128_16^3", {1, 128, 128, 16, 16, 16, 3, 2, 1}, false},
      {"conv3d_k1_96-32_64^3", {1, 96, 32, 64, 64, 64, 1, 1, 0}, false},
      {"conv3d_k1_192-64_32^3", {1, 192, 64, 32, 32, 32, 1, 1, 0}, false},
      {"conv3d_k1_96-64_32^3", {1, 96, 64, 32, 32, 32, 1, 1, 0}, false},
      {"conv3d_k1_256-128_8^3", {1, 256, 128, 8, 8, 8, 1, 1, 0}, false},
      {"conv3d_k1_48-16_32^3_n4", {4, 48, 16, 32, 32, 32, 1, 1, 0}, false},
      {"conv3d_k1_64-64_4^3_n8", {8, 64, 64, 4, 4, 4, 1, 1, 0}, false},
      {"conv3d_k1_64-192_4^3_n8", {8, 64, 192, 4, 4, 4, 1, 1, 0}, false},
      // session 10, the bf16 dispatch rule's edges: the 8^3 skip with few channel pairs, the 4^3 skip's
      // backward-weights at 2048 pairs (conv3d_fast.cpp)
      {"conv3d_k1_96-32_8^3_n8", {8, 96, 32, 8, 8, 8, 1, 1, 0}, false},
      {"conv3d_k1_32-64_4^3_n8", {8, 32, 64, 4, 4, 4, 1, 1, 0}, false},
      {"conv3d_32-64_4^3_n8", {8, 32, 64, 4, 4, 4, 3, 1, 1}, false},
      {"conv3d_32-8_8^3_n8", {8, 32, 8, 8, 8, 8, 3, 1, 1}, false},
      // session 13: the tiny-32 diffusion decoder at 4^3, the refiner decoder's first conv at 32^3 (32 + 16 skip channels)
      {"conv3d_128-64_4^3_n8", {8, 128, 64, 4, 4, 4, 3, 1, 1}, false},
      {"conv3d_48-16_32^3_n4", {4, 48, 16, 32, 32, 32, 3, 1, 1}, false},
      {"conv3d_64-8_16^3_n16", {16, 64, 8, 16, 16, 16, 3, 1, 1}, false},  // the paper-64 diffusion output
      // session 12, the paper-64 diffusion U-Net's layers outside its k3 stride-1 convs at batch 16: the
      // stride-2 downsamples, the 1x1 skips (encoder, and decoder from the concatenated skip), the
      // attention blocks' projections and qkv (group_norm_conv3d) at 8^3 (128 channels) and 4^3 (256)
      {"conv3d_s2_64-64_16^3_n16", {16, 64, 64, 16, 16, 16, 3, 2, 1}, false},
      {"conv3d_s2_128-128_8^3_n16", {16, 128, 128, 8, 8, 8, 3, 2, 1}, false},
      {"conv3d_k1_128-64_16^3_n16", {16, 128, 64, 16, 16, 16, 1, 1, 0}, false},
      {"conv3d_k1_192-64_16^3_n16", {16, 192, 64, 16, 16, 16, 1, 1, 0}, false},
      {"conv3d_k1_64-128_8^3_n16", {16, 64, 128, 8, 8, 8, 1, 1, 0}, false},
      {"conv3d_k1_256-128_8^3_n16", {16, 256, 128, 8, 8, 8, 1, 1, 0}, false},
      {"conv3d_k1_128-128_8^3_n16", {16, 128, 128, 8, 8, 8, 1, 1, 0}, false},
      {"conv3d_k1_128-384_8^3_n16", {16, 128, 384, 8, 8, 8, 1, 1, 0}, false},
      {"conv3d_k1_128-256_4^3_n16", {16, 128, 256, 4, 4, 4, 1, 1, 0}, false},
      {"conv3d_k1_512-256_4^3_n16", {16, 512, 256, 4, 4, 4, 1, 1, 0}, false},
      {"conv3d_k1_256-256_4^3_n16", {16, 256, 256, 4, 4, 4, 1, 1, 0}, false},
      {"conv3d_k1_256-768_4^3_n16", {16, 256, 768, 4, 4, 4, 1, 1, 0}, false},
      // session 12, the paper-64 VAE's and refiner's 32 <-> 64 channel transitions at batch 1 (encoder
      // and refiner down path 32 -> 64 at 32^3; decoder and refiner up path 64 -> 32 at 64^3)
      {"conv3d_32-64_32^3", {1, 32, 64, 32, 32, 32, 3, 1, 1}, false},
      {"conv3d_64-32_64^3", {1, 64, 32, 64, 64, 64, 3, 1, 1}, false},
      // session 15, the paper-64 VAE's and refiner's 1x1 skips at batch 1 besides 96 -> 32 64^3 and 96 / 192 ->
      // 64 32^3: encoder 32 -> 64 32^3 and 64 -> 128 16^3, decoder 128 -> 64 32^3 and 64 -> 32 64^3
      {"conv3d_k1_32-64_32^3", {1, 32, 64, 32, 32, 32, 1, 1, 0}, false},
      {"conv3d_k1_64-128_16^3", {1, 64, 128, 16, 16, 16, 1, 1, 0}, false},
      {"conv3d_k1_128-64_32^3", {1, 128, 64, 32, 32, 32, 1, 1, 0}, false},
      {"conv3d_k1_64-32_64^3", {1, 64, 32, 64, 64, 64, 1, 1, 0}, false},
      // session 15, the paper-64 refiner's 8^3 level at batch 1 (64 Winograd tiles)
      {"conv3d_128-128_8^3", {1, 128, 128, 8, 8, 8, 3, 1, 1}, false},
      // session 17, the paper-64 diffusion U-Net at batch 1: its 4^3 level (7 MiB of weights for 64 outputs)
      {"conv3d_256-256_4^3", {1, 256, 256, 4, 4, 4, 3, 1, 1}, false},
      // session 17, its 1x1s at 4^3 N = 1: the attention's qkv and projection, the decoder's 512 -> 256 skip
      {"conv3d_k1_256-768_4^3", {1, 256, 768, 4, 4, 4, 1, 1, 0}, false},
      {"conv3d_k1_256-256_4^3", {1, 256, 256, 4, 4, 4, 1, 1, 0}, false},
      {"conv3d_k1_512-256_4^3", {1, 512, 256, 4, 4, 4, 1, 1, 0}, false},
      // session 18, the tiny-32 refiner's and VAE's plain convs not above (batch 4): the encoder's 16 -> 32 skip and
      // second downsample at 16^3, the decoder's skips from the concatenated inputs (64 / 48 -> 32 at 16^3, 64 -> 32
      // at 8^3, 32 -> 16 at 32^3); the diffusion decoder's 64 -> 32 8^3 skip at its batch 8
      {"conv3d_k1_16-32_16^3_n4", {4, 16, 32, 16, 16, 16, 1, 1, 0}, false},
      {"conv3d_s2_32-32_16^3_n4", {4, 32, 32, 16, 16, 16, 3, 2, 1}, false},
      {"conv3d_k1_64-32_16^3_n4", {4, 64, 32, 16, 16, 16, 1, 1, 0}, false},
      {"conv3d_k1_48-32_16^3_n4", {4, 48, 32, 16, 16, 16, 1, 1, 0}, false},
      {"conv3d_k1_64-32_8^3_n4", {4, 64, 32, 8, 8, 8, 1, 1, 0}, false},
      {"conv3d_k1_32-16_32^3_n4", {4, 32, 16, 32, 32, 32, 1, 1, 0}, false},
      {"conv3d_k1_64-32_8^3_n8", {8, 64, 32, 8, 8, 8, 1, 1, 0}, false},
  };
  return v;
}

// B = batch x heads self-attentions over `tokens` tokens of `channels` channels, scale 1/sqrt(channels).
inline AttentionShape heads_attention(int B, int tokens, int channels) {
  return AttentionShape{B, channels, tokens, 1.f / std::sqrt(float(channels))};
}
inline AttentionShape self_attention(int tokens, int channels) { return heads_attention(1, tokens, channels); }

inline const std::vector<NamedShape<AttentionShape>>& bench_attention_shapes() {
  static const std::vector<NamedShape<AttentionShape>> v = {
      {"attention_4096tok_c64", self_attention(4096, 64)},
      {"attention_512tok_c256", self_attention(512, 256)},
      // the paper-64 diffusion U-Net's attention at batch 16, 4 heads: B = 64 heads of 32 channels over
      // the 512 tokens of 8^3, of 64 channels over the 64 of 4^3
      {"attention_512tok_c32_b64", heads_attention(64, 512, 32)},
      {"attention_64tok_c64_b64", heads_attention(64, 64, 64)},
  };
  return v;
}

inline const std::vector<NamedShape<GroupNormShape>>& bench_group_norm_shapes() {
  static const std::vector<NamedShape<GroupNormShape>> v = {
      {"group_norm_64ch_32^3", {1, 64, 32, 32 * 32 * 32, 1e-5f, false}},
      {"group_norm_silu_64ch_32^3", {1, 64, 32, 32 * 32 * 32, 1e-5f, true}},
  };
  return v;
}

inline const std::vector<NamedShape<GemmShape>>& bench_gemm_shapes() {
  static const std::vector<NamedShape<GemmShape>> v = {{"gemm_4096x192x64", {4096, 192, 64}}};
  return v;
}

// The test size of a benchmarked conv3d shape (see the top of this file).
inline Conv3dShape conv3d_test_size(Conv3dShape s) {
  auto cut = [](int extent, int keep, int period) {
    return extent <= keep ? extent : keep + (extent - keep) % period;
  };
  const int keep = s.stride == 1 ? 3 : 4;  // an inner output row, and stride 2's even/odd ends
  s.N = std::min(s.N, 2);
  s.D = cut(s.D, keep, s.stride);
  s.H = cut(s.H, keep, s.stride);
  s.W = cut(s.W, 16 * s.stride, 16 * s.stride);
  return s;
}

// The test size of a benchmarked attention shape: two blocks of kAttnBlock tokens plus the tail.
inline AttentionShape attention_test_size(AttentionShape s) {
  const int block = attention_detail::kAttnBlock;
  if (s.T > 2 * block) s.T = 2 * block + s.T % block;
  return s;
}

}  // namespace genudc
