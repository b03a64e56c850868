// Internal to the conv3d dispatcher (conv3d_fast.cpp): a direct forward for layers with at most
// kDirectMaxCout output channels (the 16 -> 3 output convs), vectorised over output positions instead
// of output channels. The gather kernels put VB output channels in the vector lanes, so at Cout = 3
// they leave 13 of 16 lanes idle; here the 16 lanes are 16 positions of one output row.
#pragma once
#include "conv3d.h"

namespace genudc::conv3d_detail {

constexpr int kDirectMaxCout = 4;

// k3 s1 p1 with Cout <= kDirectMaxCout and Cin >= 4 (below that the gather is as fast).
inline bool direct_accepts(const Conv3dShape& s) {
  return s.K == 3 && s.stride == 1 && s.pad == 1 && s.Cout <= kDirectMaxCout && s.Cin >= 4 && s.N > 0 &&
         s.D > 0 && s.H > 0 && s.W > 0;
}

// y (N, Cout, D, H, W) = conv3d(x, w) + b (b may be null), AVX-512; y overwritten. up = 2: x is
// (N, Cin, D / 2, H / 2, W / 2) and the conv's input its nearest 2x upsampling (even D, H, W).
void conv3d_direct_fwd_avx512(const Conv3dShape& s, const float* x, const float* w, const float* b, float* y,
                              int up = 1);
// The same in bf16 (conv3d_direct_avx512bf16.cpp, only where has_avx512_bf16): x and w rounded to bf16,
// input channels in pairs, fp32 accumulation and output.
void conv3d_direct_fwd_avx512bf16(const Conv3dShape& s, const float* x, const float* w, const float* b, float* y);

}  // namespace genudc::conv3d_detail
