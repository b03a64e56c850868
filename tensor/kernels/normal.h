// Gaussian fills for Tensor::normal: out[i] = mean + stddev * z_i, z_i ~ N(0, 1).
//
// The draws come in chunks of kNormalChunk floats. Chunk c has its own 8 xoshiro256** generators,
// seeded from `seed` and c by splitmix64 (the lanes of all chunks take disjoint pieces of one
// splitmix64 sequence), so a chunk's values depend on (seed, c) only: the result is the same for
// every thread count, and a shorter fill is a prefix of a longer one with the same seed.
// Box-Muller in float, 8 pairs at a time (AVX2 + FMA, the baseline: the same bits on every
// machine), both outputs kept: per 64 random bits two normals, z0 = r cos(theta) in out[8k..8k+7]
// and z1 = r sin(theta) in out[8k+8..8k+15] of each group of 16, with r = sqrt(-2 log u1) from 31
// bits (u1 = (k + 1/2) / 2^31 in (0, 1], so |z| reaches 6.66) and theta = 2 pi u2 from 24 bits.
// Runs over the chunks with OpenMP from 8 chunks (32768 floats) up. paper-64's diffusion noise at
// batch 16 (4M floats): 126 ms CPU per value with Rng::normal, 5.7 ms here at 1 thread (docs/training.md,
// "Session 12: the step's shared costs").
#pragma once
#include <cstdint>

namespace genudc {

inline constexpr int64_t kNormalChunk = 4096;

void normal_fill(float* out, int64_t n, uint64_t seed, float mean, float stddev);

}  // namespace genudc
