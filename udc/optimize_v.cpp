#include "optimize_v.h"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

#include "extract.h"
#include "fit.h"
#include "surface_distance.h"
#include "surface_sample.h"
#include "tensor/rng.h"

namespace genudc {

namespace {

using Eigen::Vector3d;

Vector3d vec(const Vec3d& p) { return Vector3d(p[0], p[1], p[2]); }

// Unit normals (zero for faces without area).
std::vector<Vector3d> face_normals(const TriMesh& m) {
  std::vector<Vector3d> n(m.faces.size(), Vector3d::Zero());
  for (size_t f = 0; f < m.faces.size(); ++f) {
    const Vector3d a = vec(m.vertices[size_t(m.faces[f][0])]);
    const Vector3d c = (vec(m.vertices[size_t(m.faces[f][1])]) - a).cross(vec(m.vertices[size_t(m.faces[f][2])]) - a);
    const double l = c.norm();
    if (l > 0) n[f] = c / l;
  }
  return n;
}

// A sample tied to a point of the extraction: face `face` with barycentric weights w (the point moves
// with the vertices), its fixed partner `target` on the other mesh and the normal m there.
struct Match {
  int32_t face = 0;
  double w[3] = {0, 0, 0};
  Vector3d target, m;
};

Vector3d point_on(const TriMesh& mesh, int32_t face, const double w[3]) {
  const Tri& t = mesh.faces[size_t(face)];
  return w[0] * vec(mesh.vertices[size_t(t[0])]) + w[1] * vec(mesh.vertices[size_t(t[1])]) +
         w[2] * vec(mesh.vertices[size_t(t[2])]);
}

void barycentric_on(const TriMesh& mesh, int32_t face, const Vec3d& p, double w[3]) {
  const Tri& t = mesh.faces[size_t(face)];
  const std::array<double, 3> b = closest_point_barycentric(p, mesh.vertices[size_t(t[0])], mesh.vertices[size_t(t[1])],
                                                            mesh.vertices[size_t(t[2])]);
  for (int k = 0; k < 3; ++k) w[k] = b[k];
}

// Input samples (s, m_s) -> their closest points on the extraction `out`.
void match_input(const std::vector<Vec3f>& s, const std::vector<int>& face_of, const std::vector<Vector3d>& n_in,
                 const TriMesh& out, std::vector<Match>& matches) {
  const SurfaceDistance tree(out);
  matches.resize(s.size());
#pragma omp parallel for schedule(static)
  for (int64_t i = 0; i < int64_t(s.size()); ++i) {
    const Vec3d p{s[size_t(i)][0], s[size_t(i)][1], s[size_t(i)][2]};
    Match& mt = matches[size_t(i)];
    tree.closest_face(p, &mt.face);
    barycentric_on(out, mt.face, p, mt.w);
    mt.target = vec(p);
    mt.m = n_in[size_t(face_of[size_t(i)])];
  }
}

// Samples of the extraction -> their closest points on the input.
void match_output(const TriMesh& out, int n, Rng& rng, const TriMesh& in, const SurfaceDistance& in_tree,
                  const std::vector<Vector3d>& n_in, std::vector<Match>& matches) {
  std::vector<int> face_of;
  const std::vector<Vec3f> s = sample_surface(out, n, rng, &face_of);
  matches.resize(s.size());
#pragma omp parallel for schedule(static)
  for (int64_t i = 0; i < int64_t(s.size()); ++i) {
    const Vec3d p{s[size_t(i)][0], s[size_t(i)][1], s[size_t(i)][2]};
    Match& mt = matches[size_t(i)];
    mt.face = int32_t(face_of[size_t(i)]);
    barycentric_on(out, mt.face, p, mt.w);
    int32_t h = 0;
    in_tree.closest_face(p, &h);
    double w[3];
    barycentric_on(in, h, p, w);
    mt.target = point_on(in, h, w);
    mt.m = n_in[size_t(h)];
  }
}

// The loss of the header at the extraction's current positions, one direction's matches weighted
// `scale` each; with `grad`, its gradient by vertex is added.
double loss_of(const TriMesh& out, const std::vector<Match>& matches, double scale, const VertexOptimizeOptions& o,
               std::vector<Vector3d>* grad) {
  // Unnormalised face normals c = (x1 - x0) x (x2 - x0) and the gradient by c of the normal terms.
  std::vector<Vector3d> c(out.faces.size()), gc;
  for (size_t f = 0; f < out.faces.size(); ++f) {
    const Tri& t = out.faces[f];
    const Vector3d x0 = vec(out.vertices[size_t(t[0])]);
    c[f] = (vec(out.vertices[size_t(t[1])]) - x0).cross(vec(out.vertices[size_t(t[2])]) - x0);
  }
  if (grad) gc.assign(out.faces.size(), Vector3d::Zero());
  double loss = 0;
  for (const Match& mt : matches) {
    const Tri& t = out.faces[size_t(mt.face)];
    const Vector3d d = point_on(out, mt.face, mt.w) - mt.target;
    loss += scale * o.distance_weight * d.squaredNorm();
    const double len = c[size_t(mt.face)].norm();
    const Vector3d n = len > 1e-12 ? Vector3d(c[size_t(mt.face)] / len) : Vector3d::Zero();
    const double cs = n.dot(mt.m);
    loss += scale * o.normal_weight * (1 - std::fabs(cs));
    if (!grad) continue;
    for (int k = 0; k < 3; ++k) (*grad)[size_t(t[k])] += (2 * scale * o.distance_weight * mt.w[k]) * d;
    // d(1 - |n . m|)/dc = -sign(n . m) (m - (n . m) n) / |c|
    if (len > 1e-12) gc[size_t(mt.face)] -= (scale * o.normal_weight * (cs >= 0 ? 1 : -1) / len) * (mt.m - cs * n);
  }
  if (grad)
    for (size_t f = 0; f < out.faces.size(); ++f) {  // dc = de1 x e2 + e1 x de2
      const Tri& t = out.faces[f];
      const Vector3d x0 = vec(out.vertices[size_t(t[0])]);
      const Vector3d e1 = vec(out.vertices[size_t(t[1])]) - x0, e2 = vec(out.vertices[size_t(t[2])]) - x0;
      const Vector3d g1 = e2.cross(gc[f]), g2 = gc[f].cross(e1);
      (*grad)[size_t(t[1])] += g1;
      (*grad)[size_t(t[2])] += g2;
      (*grad)[size_t(t[0])] -= g1 + g2;
    }
  return loss;
}

}  // namespace

VertexOptimizeStats optimize_vertices(const TriMesh& mesh, UdcGrid& grid, const VertexOptimizeOptions& o) {
  auto refuse = [](const std::string& what) { throw std::invalid_argument("optimize_vertices: " + what); };
  if (o.rounds < 0) refuse("rounds " + std::to_string(o.rounds) + " < 0");
  if (o.steps < 1) refuse("steps " + std::to_string(o.steps) + " < 1");
  if (o.samples < 1) refuse("samples " + std::to_string(o.samples) + " < 1");
  if (!(o.distance_weight >= 0 && o.normal_weight >= 0 && o.distance_weight + o.normal_weight > 0 &&
        std::isfinite(o.distance_weight + o.normal_weight)))
    refuse("weights must be finite, >= 0 and not both 0");
  if (!(o.step_cells > 0 && o.step_cells <= 0.5)) refuse("step " + std::to_string(o.step_cells) + " cells outside (0, 0.5]");
  VertexOptimizeStats stats;
  ExtractOptions eo;
  eo.grid_units = true;
  TriMesh out = extract_mesh(grid, eo);
  if (o.rounds <= 0 || out.faces.empty()) return stats;
  TriMesh in = mesh;  // in grid units
  for (Vec3d& p : in.vertices) p = grid.transform.to_grid(p);
  std::vector<Vector3d> n_in = face_normals(in);
  double in_area = 0;
  for (size_t f = 0; f < in.faces.size(); ++f) {
    const Tri& t = in.faces[f];
    in_area += (vec(in.vertices[size_t(t[1])]) - vec(in.vertices[size_t(t[0])]))
                   .cross(vec(in.vertices[size_t(t[2])]) - vec(in.vertices[size_t(t[0])]))
                   .norm();
  }
  if (!(in_area > 0)) return stats;
  const SurfaceDistance in_tree(in);
  Rng in_rng(o.seed);
  std::vector<int> in_face;
  const std::vector<Vec3f> in_samples = sample_surface(in, o.samples, in_rng, &in_face);

  // The cube of every extracted vertex (vertices lie strictly inside their cubes).
  const int X = grid.X;
  const size_t nv = out.vertices.size(), nc = grid.cells();
  std::vector<size_t> cube(nv);
  std::vector<Vector3d> lo(nv);
  for (size_t v = 0; v < nv; ++v) {
    int c[3];
    for (int a = 0; a < 3; ++a) c[a] = std::clamp(int(std::floor(out.vertices[v][a])), 0, X - 1);
    cube[v] = (size_t(c[0]) * size_t(X) + size_t(c[1])) * size_t(X) + size_t(c[2]);
    lo[v] = Vector3d(c[0], c[1], c[2]);
  }
  std::vector<Vec3d> best = out.vertices;
  std::vector<Match> mi, mo;
  std::vector<Vector3d> grad(nv), m1(nv), m2(nv);
  const double b1 = 0.9, b2 = 0.999;
  int step = 0;
  for (int r = 0; r <= o.rounds; ++r) {
    match_input(in_samples, in_face, n_in, out, mi);
    Rng out_rng(o.seed + 1 + uint64_t(r));
    match_output(out, o.samples, out_rng, in, in_tree, n_in, mo);
    const double scale_i = 0.5 / double(mi.size()), scale_o = 0.5 / double(mo.size());
    const double loss = loss_of(out, mi, scale_i, o, nullptr) + loss_of(out, mo, scale_o, o, nullptr);
    if (r == 0) stats.loss_fit = stats.loss_kept = loss;
    if (loss < stats.loss_kept) stats.loss_kept = loss, stats.kept_round = r, best = out.vertices;
    if (r == o.rounds) break;
    // Adam, moments restarted every round, bias correction by the global step count.
    std::fill(m1.begin(), m1.end(), Vector3d::Zero());
    std::fill(m2.begin(), m2.end(), Vector3d::Zero());
    for (int k = 0; k < o.steps; ++k) {
      std::fill(grad.begin(), grad.end(), Vector3d::Zero());
      loss_of(out, mi, scale_i, o, &grad);
      loss_of(out, mo, scale_o, o, &grad);
      ++step;
      const double c1 = 1 - std::pow(b1, step), c2 = 1 - std::pow(b2, step);
      for (size_t v = 0; v < nv; ++v) {
        m1[v] = b1 * m1[v] + (1 - b1) * grad[v];
        m2[v] = b2 * m2[v] + (1 - b2) * grad[v].cwiseProduct(grad[v]);
        for (int a = 0; a < 3; ++a) {
          const double x = out.vertices[v][a] - o.step_cells * (m1[v][a] / c1) / (std::sqrt(m2[v][a] / c2) + 1e-12);
          out.vertices[v][a] = std::clamp(x, lo[v][a] + kFitInset, lo[v][a] + 1 - kFitInset);
        }
      }
    }
  }
  for (size_t v = 0; v < nv; ++v)
    for (int a = 0; a < 3; ++a) {
      const float x = float(best[v][a] - lo[v][a]);
      grid.V[size_t(a) * nc + cube[v]] = std::clamp(x, float(kFitInset), float(1.0 - kFitInset));
    }
  return stats;
}

}  // namespace genudc
