#include "thin_shell.h"

#include <algorithm>
#include <cmath>

namespace genudc {

namespace {

constexpr double kParallel = 0.9;        // |n_f . n_g| of the two sheets of a shell
constexpr double kMinAlong = 0.3;        // |n_a| of each sheet along the line (no silhouette grazes)
constexpr double kMinThickness = 0.01;  // cells: closer pairs (duplicate faces) already cross as one
constexpr double kSplatRadius = 0.5;     // cells: a vote counts for the cubes this close to its mid-point
constexpr double kMaxSpread = 0.15;      // cells: std of a cube's mid-points along the normal
constexpr double kSnapSlack = 0.1;       // cells beyond h / 2 still moved fully ...
constexpr double kTaperSlack = 0.3;      // ... and not at all from here
constexpr double kFullBelow = 0.75;      // of the threshold: full move below, tapered to none at it

double dot3(const double a[3], const double b[3]) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }

double clamp01(double x) { return std::min(1.0, std::max(0.0, x)); }

}  // namespace

void ThinShellDetector::begin(int X, size_t n_faces, double collapse, double inflate) {
  X_ = X;
  collapse_ = collapse;
  inflate_ = inflate;
  tau_ = std::max(collapse, inflate);
  normals_.resize(3 * n_faces);
  face_range_.assign(2 * n_faces, 0);
  line_head_.assign(3 * size_t(X) * size_t(X), -1);
  crossings_.clear();
  votes_ = 0;
  if (cube_slot_.size() < size_t(X) * size_t(X) * size_t(X)) cube_slot_.resize(size_t(X) * size_t(X) * size_t(X), 0);
  for (int32_t c : cube_of_) cube_slot_[size_t(c)] = 0;  // left by a fit that threw
  cubes_.clear();
  cube_of_.clear();
}

void ThinShellDetector::set_face_normal(size_t f, const double n[3]) {
  for (int a = 0; a < 3; ++a) normals_[3 * f + size_t(a)] = float(n[a]);
  face_range_[2 * f] = face_range_[2 * f + 1] = int32_t(crossings_.size());
}

void ThinShellDetector::add_crossing(int a, int64_t ju, int64_t jw, double t, size_t f, size_t edge) {
  const size_t line = (size_t(a) * size_t(X_) + size_t(ju)) * size_t(X_) + size_t(jw);
  const float* nf = &normals_[3 * f];
  const double nfa = std::fabs(double(nf[a]));
  if (nfa >= kMinAlong) {
    for (int32_t r = line_head_[line]; r >= 0; r = crossings_[size_t(r)].prev) {
      const Crossing& c = crossings_[size_t(r)];
      if (size_t(c.face) == f) continue;
      const float* ng = &normals_[3 * size_t(c.face)];
      const double ngf = double(nf[0]) * ng[0] + double(nf[1]) * ng[1] + double(nf[2]) * ng[2];
      const double nga = std::fabs(double(ng[a]));
      if (std::fabs(ngf) < kParallel || nga < kMinAlong) continue;
      const double h = std::fabs(t - c.t) * 0.5 * (nfa + nga);
      if (h > tau_ || h < kMinThickness) continue;
      Vote v;
      const int u = (a + 1) % 3, w = (a + 2) % 3;
      v.m[a] = 0.5 * (t + c.t);
      v.m[u] = double(ju);
      v.m[w] = double(jw);
      const double s = ngf < 0 ? -1.0 : 1.0;
      double len = 0;
      for (int b = 0; b < 3; ++b) {
        v.n[b] = double(nf[b]) + s * double(ng[b]);
        len += v.n[b] * v.n[b];
      }
      len = std::sqrt(len);
      for (double& x : v.n) x /= len;
      v.h = h;
      add_vote(v);
    }
  }
  crossings_.push_back({t, int32_t(f), line_head_[line], uint32_t(edge)});
  line_head_[line] = int32_t(crossings_.size() - 1);
  face_range_[2 * f + 1] = int32_t(crossings_.size());
}

void ThinShellDetector::add_vote(const Vote& v) {
  ++votes_;
  int lo[3], hi[3];
  for (int a = 0; a < 3; ++a) {
    lo[a] = std::max(0, int(std::floor(v.m[a] - kSplatRadius)));
    hi[a] = std::min(X_ - 1, int(std::floor(v.m[a] + kSplatRadius)));
  }
  for (int i = lo[0]; i <= hi[0]; ++i)
    for (int j = lo[1]; j <= hi[1]; ++j)
      for (int k = lo[2]; k <= hi[2]; ++k) splat(v, (size_t(i) * size_t(X_) + size_t(j)) * size_t(X_) + size_t(k));
}

void ThinShellDetector::splat(const Vote& v, size_t cube) {
  int32_t& s = cube_slot_[cube];
  if (s == 0) {
    CubeVotes c{};
    for (int a = 0; a < 3; ++a) c.n_ref[a] = v.n[a];
    cubes_.push_back(c);
    cube_of_.push_back(int32_t(cube));
    s = int32_t(cubes_.size());
  }
  CubeVotes& c = cubes_[size_t(s - 1)];
  const double d = dot3(c.n_ref, v.n);
  if (std::fabs(d) < kParallel) c.conflict = true;
  const double sign = d < 0 ? -1.0 : 1.0;
  for (int a = 0; a < 3; ++a) {
    c.n[a] += sign * v.n[a];
    c.m[a] += v.m[a];
  }
  const double off = dot3(c.n_ref, v.m);
  c.d += off;
  c.dd += off * off;
  c.h += v.h;
  ++c.count;
}

int64_t ThinShellDetector::move_to_mid_surface(std::vector<Vec3d>& g, const std::vector<uint8_t>& used,
                                               std::vector<uint8_t>& moved_mask) {
  moved_mask.assign(g.size(), 0);
  int64_t moved = 0;
  for (size_t v = 0; v < g.size(); ++v) {
    if (!used[v]) continue;
    size_t cube = 0;
    for (int a = 0; a < 3; ++a) {
      const int c = std::min(X_ - 1, std::max(0, int(std::floor(g[v][a]))));
      cube = cube * size_t(X_) + size_t(c);
    }
    const int32_t s = cube_slot_[cube];
    if (s == 0) continue;
    const CubeVotes& c = cubes_[size_t(s - 1)];
    const double k = double(c.count);
    const double mean_off = c.d / k;
    if (c.conflict || c.dd / k - mean_off * mean_off > kMaxSpread * kMaxSpread) continue;
    double n[3] = {c.n[0], c.n[1], c.n[2]};
    const double len = std::sqrt(dot3(n, n));
    for (double& x : n) x /= len;
    const double h = c.h / k;
    double dist = 0;  // signed distance of the vertex from the cube's mid-plane
    for (int a = 0; a < 3; ++a) dist += n[a] * (g[v][a] - c.m[a] / k);
    const double excess = std::fabs(dist) - 0.5 * h;
    const double w_d = excess <= kSnapSlack ? 1.0 : clamp01((kTaperSlack - excess) / (kTaperSlack - kSnapSlack));
    double step;  // along n
    if (inflate_ > 0 && h > collapse_) {  // push the sheets apart to `inflate_` cells
      if (h >= inflate_ || std::fabs(dist) < 0.25 * h) continue;  // thick enough / not on a sheet
      step = (dist < 0 ? -0.5 : 0.5) * (inflate_ - h) * w_d;
    } else {  // onto the mid-plane; tapered toward the threshold unless the next step is inflating
      const double w_h = inflate_ > 0 ? 1.0 : clamp01((collapse_ - h) / ((1 - kFullBelow) * collapse_));
      step = -w_h * w_d * dist;
    }
    if (!(std::fabs(step) > 1e-9)) continue;  // duplicate faces: already on their mid-plane
    for (int a = 0; a < 3; ++a) g[v][a] += step * n[a];
    moved_mask[v] = 1;
    ++moved;
  }
  for (int32_t c : cube_of_) cube_slot_[size_t(c)] = 0;
  cube_of_.clear();
  cubes_.clear();
  return moved;
}

}  // namespace genudc
