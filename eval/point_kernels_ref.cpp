// Scalar references of point_kernels.h: readable, one output element per loop body.
#include <algorithm>
#include <cmath>

#include "point_kernels.h"

namespace genudc {

namespace {

float distance(float px, float py, float pz, float qx, float qy, float qz) {
  const float dx = px - qx, dy = py - qy, dz = pz - qz;
  return std::sqrt(std::fma(dz, dz, std::fma(dy, dy, dx * dx)));
}

float squared_distance(float px, float py, float pz, float qx, float qy, float qz) {
  const float dx = px - qx, dy = py - qy, dz = pz - qz;
  return std::fma(dz, dz, std::fma(dy, dy, dx * dx));
}

// Folds value v of index j into r: ties keep the lowest index (j ascending), a duplicate of the best
// becomes the second.
void fold(TwoMin& r, float v, int j) {
  if (v < r.best) {
    r.second = r.best;
    r.best = v;
    r.arg = j;
  } else if (v < r.second) {
    r.second = v;
  }
}

void distance_row_ref(float px, float py, float pz, const float* bx, const float* by, const float* bz, int m, float* out) {
  for (int j = 0; j < m; ++j) out[j] = distance(px, py, pz, bx[j], by[j], bz[j]);
}

TwoMin row_two_min_ref(const float* cost, const float* price, int n, float* values) {
  TwoMin r{INFINITY, INFINITY, -1};
  for (int j = 0; j < n; ++j) {
    values[j] = cost[j] + price[j];
    fold(r, values[j], j);
  }
  return r;
}

TwoMin candidates_two_min_ref(const float* cost, const uint16_t* idx, const float* price, int count) {
  TwoMin r{INFINITY, INFINITY, -1};
  for (int k = 0; k < count; ++k) fold(r, cost[k] + price[idx[k]], idx[k]);
  return r;
}

int collect_below_ref(const float* values, const float* cost, int n, float tau, int limit, uint16_t* idx, float* cost_out) {
  int c = 0;
  for (int j = 0; j < n && c <= limit; ++j)
    if (values[j] <= tau) {
      idx[c] = uint16_t(j);
      cost_out[c++] = cost[j];
    }
  return c;
}

void chamfer_minima_ref(const float* ax, const float* ay, const float* az, int na, const float* bx, const float* by,
                        const float* bz, int nb, float* min_a, float* min_b, float*) {
  for (int i = 0; i < na; ++i) {
    min_a[i] = INFINITY;
    for (int j = 0; j < nb; ++j) min_a[i] = std::min(min_a[i], squared_distance(ax[i], ay[i], az[i], bx[j], by[j], bz[j]));
  }
  for (int j = 0; j < nb; ++j) {
    min_b[j] = INFINITY;
    for (int i = 0; i < na; ++i) min_b[j] = std::min(min_b[j], squared_distance(ax[i], ay[i], az[i], bx[j], by[j], bz[j]));
  }
}

}  // namespace

const PointKernels& point_kernels_ref() {
  static const PointKernels k{distance_row_ref, row_two_min_ref, candidates_two_min_ref, collect_below_ref,
                              chamfer_minima_ref};
  return k;
}

}  // namespace genudc
