#include "fit.h"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "optimize_v.h"
#include "tensor/fileio.h"
#include "thin_shell.h"

namespace genudc {

UdcTransform normalization_for(const TriMesh& mesh, int X) {
  const Box3d box = face_bounds(mesh);
  const double side = box.longest_side();
  if (!(side > 0) || !std::isfinite(side))
    throw FileError(mesh.source.empty() ? "<mesh>" : mesh.source, "mesh has zero extent (all faces in one point)");
  UdcTransform t;
  t.scale = (double(X) - 2 * kFitMarginCells) / side;
  for (int a = 0; a < 3; ++a) t.offset[a] = 0.5 * double(X) - 0.5 * (box.lo[a] + box.hi[a]) * t.scale;
  return t;
}

namespace {

constexpr int kFixBits = 20;
constexpr int64_t kFix = int64_t(1) << kFixBits;  // fixed-point units per cell

int64_t floor_div(int64_t a, int64_t b) {  // b > 0
  const int64_t q = a / b;
  return (a % b != 0 && a < 0) ? q - 1 : q;
}

// Simulation of simplicity: every decision is made for the mesh translated by an infinitesimal
// s = (e_x, e_y, e_z), e_x >> e_y >> e_z > 0, so no mesh feature lies exactly on a grid line or node
// and all decisions (2D point-in-triangle per axis, edge ownership along the line) are those of one
// real, slightly moved mesh: a closed surface stays closed, a shared edge or vertex is crossed once.
//
// Sign of the doubled signed area of (origin, b + s2, c + s2), s2 = (s_u, s_w) the translation in the
// projection plane: det(b, c) + s_u (c_w - b_w) + s_w (b_u - c_u). `u_dominant`: s_u >> s_w.
// Antisymmetric in (b, c); 0 only when b == c.
int orientation(int64_t bu, int64_t bw, int64_t cu, int64_t cw, bool u_dominant, int64_t& det) {
  det = bu * cw - bw * cu;
  if (det != 0) return det > 0 ? 1 : -1;
  const int64_t t1 = u_dominant ? cw - bw : bu - cu;
  if (t1 != 0) return t1 > 0 ? 1 : -1;
  const int64_t t2 = u_dominant ? bu - cu : cw - bw;
  return t2 > 0 ? 1 : (t2 < 0 ? -1 : 0);
}

// Sign of n . s for the exact (unnormalised) normal n: its first nonzero component in x, y, z order.
int normal_dot_shift_sign(const __int128 n[3]) {
  for (int a = 0; a < 3; ++a)
    if (n[a] != 0) return n[a] > 0 ? 1 : -1;
  return 0;
}

// Lattice columns [jw0, jw1] (cells) that may hold a point of triangle (A, B, C) projected to (u, w),
// on the row u = pu (fixed point). Conservative: the exact orientation tests decide.
bool row_extent(const std::array<int64_t, 3>& A, const std::array<int64_t, 3>& B, const std::array<int64_t, 3>& C,
                int u, int w, int64_t pu, int64_t& jw0, int64_t& jw1) {
  double lo = INFINITY, hi = -INFINITY;
  const std::array<int64_t, 3>* P[3] = {&A, &B, &C};
  for (int e = 0; e < 3; ++e) {
    const auto& p = *P[e];
    const auto& q = *P[(e + 1) % 3];
    const int64_t pmin = std::min(p[u], q[u]), pmax = std::max(p[u], q[u]);
    if (pu < pmin || pu > pmax) continue;
    double x;
    if (p[u] == q[u]) {
      lo = std::min(lo, double(std::min(p[w], q[w])));
      hi = std::max(hi, double(std::max(p[w], q[w])));
      continue;
    }
    x = double(p[w]) + double(pu - p[u]) * double(q[w] - p[w]) / double(q[u] - p[u]);
    lo = std::min(lo, x);
    hi = std::max(hi, x);
  }
  if (lo > hi) return false;
  jw0 = int64_t(std::ceil((lo - 8.0) / double(kFix)));
  jw1 = int64_t(std::floor((hi + 8.0) / double(kFix)));
  return jw0 <= jw1;
}

// QEF sums of one cube, positions relative to its min corner.
struct CubeQef {
  double ata[6] = {0, 0, 0, 0, 0, 0};  // xx xy xz yy yz zz of sum n n^T
  double atb[3] = {0, 0, 0};           // sum n (n . p)
  double mass[3] = {0, 0, 0};          // sum p
  int count = 0;
  // w = 1 adds the crossing (p, n), w = -1 takes it back out.
  void add(const double n[3], const double p[3], double w = 1) {
    const double d = n[0] * p[0] + n[1] * p[1] + n[2] * p[2];
    ata[0] += w * n[0] * n[0];
    ata[1] += w * n[0] * n[1];
    ata[2] += w * n[0] * n[2];
    ata[3] += w * n[1] * n[1];
    ata[4] += w * n[1] * n[2];
    ata[5] += w * n[2] * n[2];
    for (int a = 0; a < 3; ++a) {
      atb[a] += w * n[a] * d;
      mass[a] += w * p[a];
    }
    count += w > 0 ? 1 : -1;
  }
};

bool inside_cube(const Eigen::Vector3d& x) {
  return (x.array() >= kFitInset).all() && (x.array() <= 1.0 - kFitInset).all();
}

// The cube's vertex in [kFitInset, 1 - kFitInset]^3; eigen-directions below cutoff * the largest are
// dropped (FitOptions::qef_cutoff).
Eigen::Vector3d solve_qef(const CubeQef& q, double cutoff) {
  Eigen::Vector3d m(q.mass[0], q.mass[1], q.mass[2]);
  m /= double(q.count);
  m = m.cwiseMax(kFitInset).cwiseMin(1.0 - kFitInset);
  Eigen::Matrix3d A;
  A << q.ata[0], q.ata[1], q.ata[2], q.ata[1], q.ata[3], q.ata[4], q.ata[2], q.ata[4], q.ata[5];
  const Eigen::Vector3d r = Eigen::Vector3d(q.atb[0], q.atb[1], q.atb[2]) - A * m;  // gradient at m
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es;
  es.computeDirect(A);
  const Eigen::Vector3d sigma = es.eigenvalues();  // ascending
  const Eigen::Matrix3d& U = es.eigenvectors();
  const Eigen::Vector3d ur = U.transpose() * r;
  const double smax = sigma[2];
  if (!(smax > 0)) return m;
  auto at = [&](double lambda) {  // minimiser of the QEF + lambda |v - m|^2 (kept directions only)
    Eigen::Vector3d d = Eigen::Vector3d::Zero();
    for (int i = 0; i < 3; ++i)
      if (sigma[i] >= cutoff * smax) d += U.col(i) * (ur[i] / (sigma[i] + lambda));
    return Eigen::Vector3d(m + d);
  };
  Eigen::Vector3d x = at(0);
  if (inside_cube(x)) return x;
  double lo = 0, hi = smax;
  for (int it = 0; it < 64 && !inside_cube(at(hi)); ++it) hi *= 4;
  if (!inside_cube(at(hi))) return m;
  for (int it = 0; it < 20; ++it) {
    const double mid = 0.5 * (lo + hi);
    if (inside_cube(at(mid))) {
      hi = mid;
    } else {
      lo = mid;
    }
  }
  return at(hi);
}

// Per-thread scratch kept between fits: slot[cube] = 1 + index into qefs (0 = no crossing yet).
// After a fit only the touched entries are reset, so a fit costs nothing per untouched cube.
struct FitScratch {
  std::vector<int32_t> slot;
  std::vector<CubeQef> qefs;
  std::vector<int32_t> cube_of;  // cube index of each qef
  std::vector<Vec3d> g;          // per mesh vertex: grid coordinates
  std::vector<std::array<int64_t, 3>> q;  // ... and their fixed-point snap
  std::vector<uint8_t> used;  // per mesh vertex: referenced by a face
  ThinShellDetector thin;
  std::vector<uint8_t> moved, redo;  // per vertex: moved onto a mid-surface; per face: has a moved vertex
  std::vector<uint32_t> counted;     // edges whose F is a crossing count (thin shells), to reset to 0/1
  void begin(size_t cells) {
    if (slot.size() < cells) slot.resize(cells, 0);  // all entries are 0 between fits
    qefs.clear();
    cube_of.clear();
    counted.clear();
  }
  void end() {
    for (int32_t c : cube_of) slot[size_t(c)] = 0;
    qefs.clear();
    cube_of.clear();
  }
};

FitScratch& fit_scratch() {
  static thread_local FitScratch s;
  return s;
}

// Fixed-point snap q = round(g * 2^20) of the grid coordinates g.
void snap_vertices(const std::vector<Vec3d>& g, const std::vector<uint8_t>& used, std::vector<std::array<int64_t, 3>>& q) {
  q.assign(g.size(), {0, 0, 0});
  for (size_t v = 0; v < g.size(); ++v)
    if (used[v])
      for (int a = 0; a < 3; ++a) q[v][a] = std::llround(g[v][a] * double(kFix));
}

struct CrossingCounts {
  int64_t axis[3] = {0, 0, 0};  // crossings per axis
  int64_t flagged = 0;          // edges flagged
};

// Unit normal of `tri` from the snapped positions (exact inputs, double arithmetic); false if degenerate.
bool face_normal(const std::vector<std::array<int64_t, 3>>& q, const Tri& tri, double n[3]) {
  const auto& A = q[size_t(tri[0])];
  const auto& B = q[size_t(tri[1])];
  const auto& C = q[size_t(tri[2])];
  double e1[3], e2[3];
  for (int a = 0; a < 3; ++a) {
    e1[a] = double(B[a] - A[a]);
    e2[a] = double(C[a] - A[a]);
  }
  n[0] = e1[1] * e2[2] - e1[2] * e2[1];
  n[1] = e1[2] * e2[0] - e1[0] * e2[2];
  n[2] = e1[0] * e2[1] - e1[1] * e2[0];
  const double len = std::sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]);
  if (!(len > 0)) return false;
  for (int a = 0; a < 3; ++a) n[a] /= len;
  return true;
}

// Adds (w = 1) or removes (w = -1) the crossing at t on the edge of axis a leaving `node` to the QEFs
// of the 4 cubes around the edge.
void add_to_cubes(FitScratch& scratch, int X, int a, const int node[3], double t, const double n[3], double w) {
  const int u = (a + 1) % 3, wax = (a + 2) % 3;
  double p[3];
  p[a] = t;
  p[u] = double(node[u]);
  p[wax] = double(node[wax]);
  for (int du = 0; du < 2; ++du)
    for (int dw = 0; dw < 2; ++dw) {
      int cube[3] = {node[0], node[1], node[2]};
      cube[u] -= du;
      cube[wax] -= dw;
      const size_t ci = (size_t(cube[0]) * size_t(X) + size_t(cube[1])) * size_t(X) + size_t(cube[2]);
      int32_t& s = scratch.slot[ci];
      if (s == 0) {
        scratch.qefs.emplace_back();
        scratch.cube_of.push_back(int32_t(ci));
        s = int32_t(scratch.qefs.size());
      }
      const double local[3] = {p[0] - cube[0], p[1] - cube[1], p[2] - cube[2]};
      scratch.qefs[size_t(s - 1)].add(n, local, w);
    }
}

// Every crossing of the faces (fixed-point corners q; only faces with only[f] != 0 when `only` is
// given) with the inner lattice lines: the F flags and the QEF sums of the 4 cubes around each crossed
// edge. With `counting`, F counts the crossings per edge (so that a face's crossings can be taken back
// out) and the edges are listed in scratch.counted; with `thin`, the thin-shell votes are collected.
void intersect_faces(const TriMesh& mesh, const std::vector<std::array<int64_t, 3>>& q, UdcGrid& grid,
                     FitScratch& scratch, ThinShellDetector* thin, bool counting, const std::vector<uint8_t>* only,
                     CrossingCounts& counts) {
  const int X = grid.X;
  const int64_t Xi = X;
  for (size_t f = 0; f < mesh.faces.size(); ++f) {
    if (only && !(*only)[f]) continue;
    const Tri& tri = mesh.faces[f];
    const auto& A = q[size_t(tri[0])];
    const auto& B = q[size_t(tri[1])];
    const auto& C = q[size_t(tri[2])];
    double n[3];
    if (!face_normal(q, tri, n)) continue;  // degenerate in 3D: zero area in every projection
    if (thin) thin->set_face_normal(f, n);
    // Exact normal (fixed-point cross product) for the tie rules.
    __int128 nx[3];
    for (int a = 0; a < 3; ++a) {
      const int b1 = (a + 1) % 3, b2 = (a + 2) % 3;
      nx[a] = __int128(B[b1] - A[b1]) * (C[b2] - A[b2]) - __int128(B[b2] - A[b2]) * (C[b1] - A[b1]);
    }
    const int ns = normal_dot_shift_sign(nx);

    for (int a = 0; a < 3; ++a) {  // lines parallel to axis a
      const int u = (a + 1) % 3, w = (a + 2) % 3;
      // Lattice lines (ju, jw) inside the projected bounding box, restricted to inner edges [1, X).
      const int64_t umin = std::max<int64_t>(1, -floor_div(-std::min({A[u], B[u], C[u]}), kFix));
      const int64_t umax = std::min<int64_t>(Xi - 1, floor_div(std::max({A[u], B[u], C[u]}), kFix));
      if (umin > umax) continue;
      const int64_t wmin = std::max<int64_t>(1, -floor_div(-std::min({A[w], B[w], C[w]}), kFix));
      const int64_t wmax = std::min<int64_t>(Xi - 1, floor_div(std::max({A[w], B[w], C[w]}), kFix));
      if (wmin > wmax) continue;
      if (nx[a] == 0) continue;  // parallel to the line: zero projected area
      // The translation's components in the projection plane (u, w): e_y >> e_z for x-lines,
      // e_x >> e_z for y-lines (w = x dominates), e_x >> e_y for z-lines.
      const bool u_dominant = (a != 1);
      // Where a crossing lies exactly on node i, the moved mesh crosses at i + (n . s) / n_a.
      const bool node_hit_goes_up = (ns > 0) == (nx[a] > 0);
      for (int64_t ju = umin; ju <= umax; ++ju) {
        // Candidate lines of this row: the triangle's w-extent on the line u = ju, widened by a few
        // fixed-point units against rounding (the exact test below decides).
        int64_t jw0, jw1;
        if (!row_extent(A, B, C, u, w, ju * kFix, jw0, jw1)) continue;
        jw0 = std::max(jw0, wmin);
        jw1 = std::min(jw1, wmax);
        for (int64_t jw = jw0; jw <= jw1; ++jw) {
          const int64_t pu = ju * kFix, pw = jw * kFix;
          const int64_t au = A[u] - pu, aw = A[w] - pw, bu = B[u] - pu, bw = B[w] - pw, cu = C[u] - pu, cw = C[w] - pw;
          int64_t da, db, dc;  // da: weight of A = signed area (P, B, C), ...
          const int sa = orientation(bu, bw, cu, cw, u_dominant, da);
          if (sa == 0) continue;
          const int sb = orientation(cu, cw, au, aw, u_dominant, db);
          if (sb != sa) continue;
          const int sc = orientation(au, aw, bu, bw, u_dominant, dc);
          if (sc != sa) continue;
          __int128 sum = __int128(da) + db + dc;
          __int128 num = __int128(da) * A[a] + __int128(db) * B[a] + __int128(dc) * C[a];
          if (sum < 0) {
            sum = -sum;
            num = -num;
          }
          if (sum == 0) continue;
          // The crossing at t (cells) belongs to edge floor(t); exactly on a node, to the edge the
          // moved mesh crosses.
          const __int128 den = sum * kFix;
          __int128 fl = num / den;
          const __int128 rem = num % den;
          if (rem != 0 && num < 0) fl -= 1;
          if (rem == 0 && !node_hit_goes_up) fl -= 1;
          if (fl < 0 || fl >= Xi) continue;
          const int64_t i = int64_t(fl);
          const double t = double(num) / double(sum) / double(kFix);
          int node[3];
          node[a] = int(i);
          node[u] = int(ju);
          node[w] = int(jw);
          const size_t e = grid.at(a, node[0], node[1], node[2]);
          if (thin) thin->add_crossing(a, ju, jw, t, f, e);
          uint8_t& flag = grid.F[e];
          if (counting) {
            counts.flagged += flag == 0;
            flag = uint8_t(flag + (flag < 255));  // saturated: never taken back out
            scratch.counted.push_back(uint32_t(e));
          } else {
            counts.flagged += 1 - flag;
            flag = 1;
          }
          ++counts.axis[a];
          add_to_cubes(scratch, X, a, node, t, n, 1.0);
        }
      }
    }
  }
}

// Thin shells, after a first pass with the detector: moves the vertices onto the mid-surfaces it voted
// for, takes the crossings of every face with a moved vertex back out of F and the QEFs, and
// intersects those faces again where they now are. Returns the number of vertices moved.
int64_t collapse_thin_shells(const TriMesh& mesh, UdcGrid& grid, FitScratch& scratch, CrossingCounts& counts) {
  ThinShellDetector& thin = scratch.thin;
  const int64_t moved = thin.move_to_mid_surface(scratch.g, scratch.used, scratch.moved);
  if (moved == 0) return 0;
  const size_t X = size_t(grid.X);
  scratch.redo.assign(mesh.faces.size(), 0);
  for (size_t f = 0; f < mesh.faces.size(); ++f) {
    const Tri& tri = mesh.faces[f];
    if (!(scratch.moved[size_t(tri[0])] || scratch.moved[size_t(tri[1])] || scratch.moved[size_t(tri[2])])) continue;
    scratch.redo[f] = 1;
    double n[3];
    if (!face_normal(scratch.q, tri, n)) continue;  // the normal its crossings were added with
    for (const ThinShellDetector::Crossing* c = thin.face_begin(f); c != thin.face_end(f); ++c) {
      const size_t e = c->edge;  // ((a X + i) X + j) X + k
      const int a = int(e / (X * X * X));
      const int node[3] = {int(e / (X * X) % X), int(e / X % X), int(e % X)};
      uint8_t& flag = grid.F[e];
      if (flag < 255) {
        --flag;
        counts.flagged -= flag == 0;
      }
      --counts.axis[a];
      add_to_cubes(scratch, grid.X, a, node, c->t, n, -1.0);
    }
  }
  for (size_t v = 0; v < scratch.g.size(); ++v)
    if (scratch.moved[v])
      for (int a = 0; a < 3; ++a) scratch.q[v][a] = std::llround(scratch.g[v][a] * double(kFix));
  intersect_faces(mesh, scratch.q, grid, scratch, nullptr, true, &scratch.redo, counts);
  return moved;
}

}  // namespace

UdcGrid fit_udc(const TriMesh& mesh, int X, FitStats* stats, const FitOptions& options) {
  return fit_udc_with(mesh, X, normalization_for(mesh, X), stats, options);
}

UdcGrid fit_udc_with(const TriMesh& mesh, int X, const UdcTransform& transform, FitStats* stats,
                     const FitOptions& options) {
  UdcGrid grid;
  fit_udc_into(mesh, X, transform, grid, stats, options);
  return grid;
}

void fit_udc_into(const TriMesh& mesh, int X, const UdcTransform& transform, UdcGrid& grid, FitStats* stats,
                  const FitOptions& options) {
  if (X < 2 || X > kFitMaxResolution)
    throw std::invalid_argument("fit: resolution " + std::to_string(X) + " outside [2, 512]");
  if (!(options.qef_cutoff > 0 && options.qef_cutoff < 1))
    throw std::invalid_argument("fit: QEF cut-off " + std::to_string(options.qef_cutoff) + " outside (0, 1)");
  if (options.optimize_rounds < 0)
    throw std::invalid_argument("fit: vertex optimisation rounds " + std::to_string(options.optimize_rounds) + " < 0");
  grid.X = X;
  const size_t nc = grid.cells();
  grid.F.assign(3 * nc, 0);
  grid.V.assign(3 * nc, 0.5f);
  grid.transform = transform;
  grid.source = mesh.source;
  FitScratch& scratch = fit_scratch();
  scratch.begin(nc);

  // Grid coordinates of every vertex a face uses. Vertices no face uses are not geometry (files carry
  // stray ones, far away or not): they are neither checked nor snapped.
  std::vector<uint8_t>& used = scratch.used;
  used.assign(mesh.vertices.size(), 0);
  for (const Tri& tri : mesh.faces)
    for (int32_t v : tri) used[size_t(v)] = 1;
  std::vector<Vec3d>& g = scratch.g;
  g.assign(mesh.vertices.size(), {0, 0, 0});
  for (size_t v = 0; v < mesh.vertices.size(); ++v) {
    if (!used[v]) continue;
    g[v] = transform.to_grid(mesh.vertices[v]);
    for (int a = 0; a < 3; ++a)
      if (!(g[v][a] >= -double(X) && g[v][a] <= 2.0 * double(X)))
        throw std::invalid_argument(mesh.source + ": vertex " + std::to_string(v) +
                                    " lies far outside the grid of the given transform");
  }
  snap_vertices(g, used, scratch.q);

  ThinShellDetector* thin = nullptr;
  if (options.thin_shell_cells > 0 || options.thick_shell_cells > 0) {
    scratch.thin.begin(X, mesh.faces.size(), options.thin_shell_cells, options.thick_shell_cells);
    thin = &scratch.thin;
  }
  CrossingCounts counts;
  intersect_faces(mesh, scratch.q, grid, scratch, thin, thin != nullptr, nullptr, counts);
  int64_t votes = 0, moved = 0;
  if (thin) {
    votes = thin->votes();
    if (votes > 0) moved = collapse_thin_shells(mesh, grid, scratch, counts);
    for (uint32_t e : scratch.counted) grid.F[e] = grid.F[e] > 0;  // counts -> flags
  }

  std::vector<CubeQef>& qefs = scratch.qefs;
  std::vector<int32_t>& cube_of = scratch.cube_of;
  int64_t used_cubes = 0;
  for (size_t s = 0; s < qefs.size(); ++s) {
    if (qefs[s].count == 0) continue;  // all its crossings were taken back out: no vertex
    ++used_cubes;
    const Eigen::Vector3d x = solve_qef(qefs[s], options.qef_cutoff);
    for (int a = 0; a < 3; ++a) {
      const float v = std::min(std::max(float(x[a]), float(kFitInset)), float(1.0 - kFitInset));
      grid.V[size_t(a) * nc + size_t(cube_of[s])] = v;
    }
  }
  if (stats) {
    stats->crossings = counts.axis[0] + counts.axis[1] + counts.axis[2];
    for (int a = 0; a < 3; ++a) stats->crossings_axis[a] = counts.axis[a];
    stats->flagged_edges = counts.flagged;
    stats->thin_votes = votes;
    stats->thin_moved = moved;
    stats->used_cubes = used_cubes;
  }
  scratch.end();
  if (options.optimize_rounds > 0) {
    VertexOptimizeOptions vo;
    vo.rounds = options.optimize_rounds;
    optimize_vertices(mesh, grid, vo);
  }
}

}  // namespace genudc
