// conv3d kernels on raw NCDHW buffers. The dispatched entry points pick the first fast kernel that
// accepts the shape (bf16 on AVX512-BF16 when asked for, else AVX-512 or AVX2, tensor/cpu.h and bf16.h) and
// fall back to the scalar reference.
// Contracts: fwd OVERWRITES y; bwd_data and bwd_weights ACCUMULATE (+=) into gx / gw / gb.
// The reference kernels are templates (float for the fallback, double for gradient checks).
#pragma once
#include <cstdint>

#include "tensor/cpu.h"
#include "tensor/precision.h"

namespace genudc {

struct Conv3dShape {
  int N, Cin, Cout;  // batch, input and output channels
  int D, H, W;       // input extents
  int K;             // kernel extent (cubic): 1 or 3
  int stride;        // 1 or 2
  int pad;           // 0 or 1 (zero padding, every side)
  int OD() const { return (D + 2 * pad - K) / stride + 1; }
  int OH() const { return (H + 2 * pad - K) / stride + 1; }
  int OW() const { return (W + 2 * pad - K) / stride + 1; }
  double flops() const { return 2.0 * N * Cout * Cin * K * K * K * double(OD()) * OH() * OW(); }
};

// x: (N, Cin, D, H, W)  w: (Cout, Cin, K, K, K)  b: (Cout) or null  y: (N, Cout, OD, OH, OW)
void conv3d_fwd(const Conv3dShape& s, const float* x, const float* w, const float* b, float* y,
                Precision prec = Precision::fp32);
// y = res + conv3d(x, w, b) (res: y's shape) where conv3d_fwd runs Winograd (fp32 or bf16), the residual
// added as each value is stored: the bits of conv3d_fwd and then res + y, without the pass over y.
// False, touching nothing, where conv3d_fwd runs another kernel (the caller adds).
bool conv3d_fwd_residual(const Conv3dShape& s, const float* x, const float* w, const float* b, const float* res,
                         float* y, Precision prec = Precision::fp32);
// gy: (N, Cout, OD, OH, OW)  w  ->  gx: (N, Cin, D, H, W) +=
void conv3d_bwd_data(const Conv3dShape& s, const float* gy, const float* w, float* gx,
                     Precision prec = Precision::fp32);
// The same with gx OVERWRITTEN (=, not +=): what zeroing gx and calling conv3d_bwd_data give, without
// the zeroing pass (the fp32 SIMD kernels store instead of adding; the others zero gx first).
void conv3d_bwd_data_overwrite(const Conv3dShape& s, const float* gy, const float* w, float* gx,
                               Precision prec = Precision::fp32);
// True where conv3d_bwd_data's += gives, onto any gx, the bits of gx + what conv3d_bwd_data_overwrite
// stores: the kernel it runs adds its finished value last (Winograd's stores; the pointwise GEMMs, fp32
// and bf16, whose beta-1 store is one FMA 1 * gx + v; the fp32 NCDHW pointwise product; the gather kernels'
// row stores, fp32 and bf16: every shape the SIMD kernels take). A gradient that exists already can then take gx
// directly instead of from a buffer and an add pass over both (ops/conv3d.cpp).
bool conv3d_bwd_data_adds_last(const Conv3dShape& s, Precision prec = Precision::fp32);
// x, gy  ->  gw: (Cout, Cin, K, K, K) +=,  gb: (Cout) += (gb may be null; its sum stays fp32).
// overwrite: gw = (gb still +=), the bits of zeroing gw and accumulating, without the zeroing pass where
// the kernel sums into gw (the direct and Winograd backward-weights, fp32 and bf16, store 0 + their sum);
// the others zero gw first.
void conv3d_bwd_weights(const Conv3dShape& s, const float* x, const float* gy, float* gw, float* gb,
                        Precision prec = Precision::fp32, bool overwrite = false);
// Both backward passes of a pointwise conv in one, gy read from memory once (per chunk of voxels the weight
// sums, then its gx columns): gx += (= with overwrite_gx) what conv3d_bwd_data gives, bit for bit; gw = the
// fp32 NCDHW backward-weights' sums (conv3d_bwd_weights' bits up to kPointwiseWgradPairs channel pairs, past
// them it runs the blocked kernel); gb += what conv3d_bwd_weights adds. Where conv3d_bwd_pointwise_takes: the
// fp32 NCDHW product runs the backward-data in that precision and the backward-weights is fp32 (grids of at
// least 32^3 voxels, up to kPointwiseFusedPairs, conv3d_pointwise.h).
bool conv3d_bwd_pointwise_takes(const Conv3dShape& s, Precision prec = Precision::fp32);
void conv3d_bwd_pointwise(const Conv3dShape& s, const float* x, const float* gy, const float* w, float* gx,
                          bool overwrite_gx, float* gw, float* gb, Precision prec = Precision::fp32);

// conv3d of the nearest 2x upsampling of x without writing it: x (N, Cin, D / 2, H / 2, W / 2), s the
// conv on the upsampled (N, Cin, D, H, W); the same bits as upsampling and calling conv3d_fwd /
// conv3d_bwd_weights. Only where the fp32 SIMD kernels run (prec fp32, a SIMD ISA, K = 3, even D, H,
// W) or, under bf16, bf16 Winograd (even D, H, W); false, touching nothing, elsewhere (the caller upsamples).
bool conv3d_fwd_upsampled(const Conv3dShape& s, const float* x, const float* w, const float* b, float* y,
                          Precision prec = Precision::fp32);
bool conv3d_bwd_weights_upsampled(const Conv3dShape& s, const float* x, const float* gy, float* gw, float* gb,
                                  Precision prec = Precision::fp32, bool overwrite = false);

// The SIMD kernels for one ISA (what the dispatchers call for best_isa()); tests use them to cover
// both ISAs. They return false, touching nothing, when they do not accept the shape.
bool conv3d_fwd_simd(Isa isa, const Conv3dShape& s, const float* x, const float* w, const float* b, float* y);
// overwrite: gx = instead of += (conv3d_bwd_data_overwrite).
bool conv3d_bwd_data_simd(Isa isa, const Conv3dShape& s, const float* gy, const float* w, float* gx,
                          bool overwrite = false);
bool conv3d_bwd_weights_simd(Isa isa, const Conv3dShape& s, const float* x, const float* gy, float* gw, float* gb,
                             bool overwrite = false);

// The bf16 kernels (vdpbf16ps, conv3d_bf16.cpp), same contracts; false, touching nothing, without
// AVX512-BF16 (has_avx512_bf16, bf16.h) or for the pointwise 1x1x1 shape (a GEMM in fp32).
bool conv3d_fwd_bf16(const Conv3dShape& s, const float* x, const float* w, const float* b, float* y);
bool conv3d_bwd_data_bf16(const Conv3dShape& s, const float* gy, const float* w, float* gx, bool overwrite = false);
bool conv3d_bwd_weights_bf16(const Conv3dShape& s, const float* x, const float* gy, float* gw, float* gb,
                             bool overwrite = false);

template <class T> void conv3d_fwd_ref(const Conv3dShape& s, const T* x, const T* w, const T* b, T* y);
template <class T> void conv3d_bwd_data_ref(const Conv3dShape& s, const T* gy, const T* w, T* gx);
template <class T> void conv3d_bwd_weights_ref(const Conv3dShape& s, const T* x, const T* gy, T* gw, T* gb);

}  // namespace genudc
