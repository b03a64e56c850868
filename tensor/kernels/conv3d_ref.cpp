// Scalar reference conv3d (fwd, bwd_data, bwd_weights), one output element per loop body, in the
// oneDNN ref_convolution style. Sums run in double; T = float is the fallback, T = double the
// gradient-check twin. Every output element is owned by one loop iteration (race-free OpenMP).
#include <cstdint>

#include "conv3d.h"

namespace genudc {

namespace {
// Flat NCDHW index of (n, c, d, h, w) in a (N, C, D, H, W) buffer.
inline int64_t idx5(int n, int c, int d, int h, int w, int C, int D, int H, int W) {
  return (((int64_t(n) * C + c) * D + d) * H + h) * W + w;
}
}  // namespace

// x: (N, Cin, D, H, W)  w: (Cout, Cin, K, K, K)  b: (Cout) or null  ->  y: (N, Cout, OD, OH, OW) =
template <class T>
void conv3d_fwd_ref(const Conv3dShape& s, const T* x, const T* w, const T* b, T* y) {
  const int N = s.N, Cin = s.Cin, Cout = s.Cout, D = s.D, H = s.H, W = s.W, K = s.K;
  const int OD = s.OD(), OH = s.OH(), OW = s.OW(), KS = s.stride, P = s.pad;
#pragma omp parallel for collapse(2) schedule(static)
  for (int n = 0; n < N; ++n)
    for (int oc = 0; oc < Cout; ++oc)
      for (int od = 0; od < OD; ++od)
        for (int oh = 0; oh < OH; ++oh)
          for (int ow = 0; ow < OW; ++ow) {
            double acc = b ? double(b[oc]) : 0.0;
            for (int ic = 0; ic < Cin; ++ic)
              for (int kd = 0; kd < K; ++kd)
                for (int kh = 0; kh < K; ++kh)
                  for (int kw = 0; kw < K; ++kw) {
                    const int id = od * KS - P + kd, ih = oh * KS - P + kh, iw = ow * KS - P + kw;
                    if (id < 0 || id >= D || ih < 0 || ih >= H || iw < 0 || iw >= W) continue;
                    acc += double(x[idx5(n, ic, id, ih, iw, Cin, D, H, W)]) *
                           double(w[idx5(oc, ic, kd, kh, kw, Cin, K, K, K)]);
                  }
            y[idx5(n, oc, od, oh, ow, Cout, OD, OH, OW)] = T(acc);
          }
}

// gy: (N, Cout, OD, OH, OW)  w: (Cout, Cin, K, K, K)  ->  gx: (N, Cin, D, H, W) +=
// A gather over input positions: id = od * stride - pad + kd  <=>  od = (id + pad - kd) / stride.
template <class T>
void conv3d_bwd_data_ref(const Conv3dShape& s, const T* gy, const T* w, T* gx) {
  const int N = s.N, Cin = s.Cin, Cout = s.Cout, D = s.D, H = s.H, W = s.W, K = s.K;
  const int OD = s.OD(), OH = s.OH(), OW = s.OW(), KS = s.stride, P = s.pad;
  // The output coordinate o that tap k reads input coordinate i from, or -1.
  auto out_coord = [KS, P](int i, int k, int O) {
    const int t = i + P - k;
    if (t < 0 || t % KS != 0 || t / KS >= O) return -1;
    return t / KS;
  };
#pragma omp parallel for collapse(2) schedule(static)
  for (int n = 0; n < N; ++n)
    for (int ic = 0; ic < Cin; ++ic)
      for (int id = 0; id < D; ++id)
        for (int ih = 0; ih < H; ++ih)
          for (int iw = 0; iw < W; ++iw) {
            double acc = 0.0;
            for (int oc = 0; oc < Cout; ++oc)
              for (int kd = 0; kd < K; ++kd)
                for (int kh = 0; kh < K; ++kh)
                  for (int kw = 0; kw < K; ++kw) {
                    const int od = out_coord(id, kd, OD), oh = out_coord(ih, kh, OH), ow = out_coord(iw, kw, OW);
                    if (od < 0 || oh < 0 || ow < 0) continue;
                    acc += double(gy[idx5(n, oc, od, oh, ow, Cout, OD, OH, OW)]) *
                           double(w[idx5(oc, ic, kd, kh, kw, Cin, K, K, K)]);
                  }
            T& out = gx[idx5(n, ic, id, ih, iw, Cin, D, H, W)];
            out = T(double(out) + acc);
          }
}

// x: (N, Cin, D, H, W)  gy: (N, Cout, OD, OH, OW)  ->  gw: (Cout, Cin, K, K, K) +=,  gb: (Cout) +=
template <class T>
void conv3d_bwd_weights_ref(const Conv3dShape& s, const T* x, const T* gy, T* gw, T* gb) {
  const int N = s.N, Cin = s.Cin, Cout = s.Cout, D = s.D, H = s.H, W = s.W, K = s.K;
  const int OD = s.OD(), OH = s.OH(), OW = s.OW(), KS = s.stride, P = s.pad;
#pragma omp parallel for collapse(2) schedule(static)
  for (int oc = 0; oc < Cout; ++oc)
    for (int ic = 0; ic < Cin; ++ic)
      for (int kd = 0; kd < K; ++kd)
        for (int kh = 0; kh < K; ++kh)
          for (int kw = 0; kw < K; ++kw) {
            double acc = 0.0;
            for (int n = 0; n < N; ++n)
              for (int od = 0; od < OD; ++od)
                for (int oh = 0; oh < OH; ++oh)
                  for (int ow = 0; ow < OW; ++ow) {
                    const int id = od * KS - P + kd, ih = oh * KS - P + kh, iw = ow * KS - P + kw;
                    if (id < 0 || id >= D || ih < 0 || ih >= H || iw < 0 || iw >= W) continue;
                    acc += double(x[idx5(n, ic, id, ih, iw, Cin, D, H, W)]) *
                           double(gy[idx5(n, oc, od, oh, ow, Cout, OD, OH, OW)]);
                  }
            T& out = gw[idx5(oc, ic, kd, kh, kw, Cin, K, K, K)];
            out = T(double(out) + acc);
          }
  if (!gb) return;
  const int64_t OS = int64_t(OD) * OH * OW;
#pragma omp parallel for schedule(static)
  for (int oc = 0; oc < Cout; ++oc) {
    double acc = 0.0;
    for (int n = 0; n < N; ++n)
      for (int64_t o = 0; o < OS; ++o) acc += double(gy[(int64_t(n) * Cout + oc) * OS + o]);
    gb[oc] = T(double(gb[oc]) + acc);
  }
}

template void conv3d_fwd_ref<float>(const Conv3dShape&, const float*, const float*, const float*, float*);
template void conv3d_fwd_ref<double>(const Conv3dShape&, const double*, const double*, const double*, double*);
template void conv3d_bwd_data_ref<float>(const Conv3dShape&, const float*, const float*, float*);
template void conv3d_bwd_data_ref<double>(const Conv3dShape&, const double*, const double*, double*);
template void conv3d_bwd_weights_ref<float>(const Conv3dShape&, const float*, const float*, float*, float*);
template void conv3d_bwd_weights_ref<double>(const Conv3dShape&, const double*, const double*, double*, double*);

}  // namespace genudc
