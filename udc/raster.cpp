#include "raster.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

namespace genudc {

namespace {

Vec3d sub(const Vec3d& a, const Vec3d& b) { return {a[0] - b[0], a[1] - b[1], a[2] - b[2]}; }
double dot(const Vec3d& a, const Vec3d& b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }
Vec3d cross(const Vec3d& a, const Vec3d& b) {
  return {a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]};
}
Vec3d normalized(const Vec3d& a) {
  const double n = std::sqrt(dot(a, a));
  if (!(n > 0)) throw std::invalid_argument("camera: degenerate direction");
  return {a[0] / n, a[1] / n, a[2] / n};
}

// A vertex in screen space: sx, sy in pixels, z = depth along the view axis.
struct ScreenVertex {
  double sx, sy, z;
};

std::vector<ScreenVertex> project(const TriMesh& mesh, const Camera& cam, int width, int height) {
  Vec3d r, u, f;
  camera_frame(cam, r, u, f);
  const double aspect = double(width) / height;
  const double t = std::tan(cam.fov_y_deg * M_PI / 360.0);
  std::vector<ScreenVertex> out(mesh.vertices.size());
  for (size_t i = 0; i < mesh.vertices.size(); ++i) {
    const Vec3d d = sub(mesh.vertices[i], cam.eye);
    const double x = dot(d, r), y = dot(d, u), z = dot(d, f);
    double nx, ny;  // normalised device coordinates in [-1, 1]
    if (cam.perspective) {
      nx = x / (z * t * aspect);
      ny = y / (z * t);
    } else {
      nx = x / (cam.half_height * aspect);
      ny = y / cam.half_height;
    }
    out[i] = {(nx + 1) * 0.5 * width, (1 - ny) * 0.5 * height, z};
  }
  return out;
}

// Calls visit(x, y, w0, w1, w2) for every covered pixel of the triangle (a, b, c) with its
// barycentric weights (normalised to sum 1). Top-left fill rule, two-sided.
template <class Visit>
void scan_triangle(ScreenVertex a, ScreenVertex b, ScreenVertex c, int width, int height, Visit&& visit) {
  double area = (b.sx - a.sx) * (c.sy - a.sy) - (b.sy - a.sy) * (c.sx - a.sx);
  if (area == 0 || !std::isfinite(area)) return;
  const bool swapped = area < 0;  // make the winding consistent: swap b and c
  if (swapped) {
    std::swap(b, c);
    area = -area;
  }
  const int x0 = std::max(0, int(std::floor(std::min({a.sx, b.sx, c.sx}))));
  const int x1 = std::min(width - 1, int(std::ceil(std::max({a.sx, b.sx, c.sx}))));
  const int y0 = std::max(0, int(std::floor(std::min({a.sy, b.sy, c.sy}))));
  const int y1 = std::min(height - 1, int(std::ceil(std::max({a.sy, b.sy, c.sy}))));
  if (x0 > x1 || y0 > y1) return;
  // Edge function of edge p->q at point s: positive inside (with this winding).
  struct Edge {
    double a, b, c;  // e(x, y) = a x + b y + c
    bool top_left;
  };
  auto make_edge = [](const ScreenVertex& p, const ScreenVertex& q) {
    Edge e;
    e.a = -(q.sy - p.sy);
    e.b = q.sx - p.sx;
    e.c = -(e.a * p.sx + e.b * p.sy);
    // An edge shared by two triangles runs in opposite directions in them, so exactly one of the
    // two claims the pixels on it: the one where it has dy > 0, or dy == 0 and dx < 0.
    const double dx = q.sx - p.sx, dy = q.sy - p.sy;
    e.top_left = (dy == 0 && dx < 0) || dy > 0;
    return e;
  };
  // Winding: area = (b-a) x (c-a) > 0. The inside of edge p->q is where cross(q-p, s-p) > 0, i.e.
  // (q.sx - p.sx)(s.sy - p.sy) - (q.sy - p.sy)(s.sx - p.sx) > 0, which is e.a s.sx + e.b s.sy + e.c.
  const Edge e0 = make_edge(b, c), e1 = make_edge(c, a), e2 = make_edge(a, b);
  const double inv_area = 1.0 / area;
  auto inside = [&](int x, double py, double& w0, double& w1, double& w2) {
    const double px = x + 0.5;
    w0 = e0.a * px + e0.b * py + e0.c;
    w1 = e1.a * px + e1.b * py + e1.c;
    w2 = e2.a * px + e2.b * py + e2.c;
    if (w0 < 0 || w1 < 0 || w2 < 0) return false;
    return !((w0 == 0 && !e0.top_left) || (w1 == 0 && !e1.top_left) || (w2 == 0 && !e2.top_left));
  };
  for (int y = y0; y <= y1; ++y) {
    const double py = y + 0.5;
    // The covered pixels of a row are contiguous (convexity). Solve each edge for its crossing to
    // get the span, then settle both ends with the exact per-pixel test above.
    double lo = x0, hi = x1 + 1;
    for (const Edge* e : {&e0, &e1, &e2}) {
      const double rest = e->b * py + e->c;  // e(x) = a x + rest, over pixel centres x + 0.5
      if (e->a > 0) lo = std::max(lo, -rest / e->a - 0.5);
      else if (e->a < 0) hi = std::min(hi, -rest / e->a - 0.5);
      else if (rest < 0) lo = hi + 1;  // horizontal edge with the row outside
    }
    if (!(lo <= hi + 1)) continue;
    // Clamp in double first: a near-vertical edge can put lo / hi far outside the int range.
    int xs = int(std::clamp(std::floor(lo) - 1, double(x0), double(x1) + 1));
    int xe = int(std::clamp(std::ceil(hi) + 1, double(x0) - 1, double(x1)));
    double w0, w1, w2;
    while (xs <= xe && !inside(xs, py, w0, w1, w2)) ++xs;
    while (xe >= xs && !inside(xe, py, w0, w1, w2)) --xe;
    for (int x = xs; x <= xe; ++x) {
      inside(x, py, w0, w1, w2);
      // Weights in the caller's vertex order (a, b, c).
      if (swapped) std::swap(w1, w2);
      visit(x, y, w0 * inv_area, w1 * inv_area, w2 * inv_area);
    }
  }
}

}  // namespace

void camera_frame(const Camera& cam, Vec3d& right, Vec3d& up, Vec3d& forward) {
  forward = normalized(sub(cam.target, cam.eye));
  right = normalized(cross(forward, cam.up));
  up = cross(right, forward);
}

RasterImage rasterize(const TriMesh& mesh, const Camera& cam, int width, int height) {
  if (width <= 0 || height <= 0) throw std::invalid_argument("rasterize: image size must be positive");
  RasterImage img;
  img.width = width;
  img.height = height;
  img.depth.assign(size_t(width) * height, std::numeric_limits<float>::infinity());
  img.face.assign(size_t(width) * height, -1);
  const std::vector<ScreenVertex> sv = project(mesh, cam, width, height);
  for (size_t f = 0; f < mesh.faces.size(); ++f) {
    const ScreenVertex& a = sv[mesh.faces[f][0]];
    const ScreenVertex& b = sv[mesh.faces[f][1]];
    const ScreenVertex& c = sv[mesh.faces[f][2]];
    if (cam.perspective && (a.z < cam.near || b.z < cam.near || c.z < cam.near)) continue;
    scan_triangle(a, b, c, width, height, [&](int x, int y, double w0, double w1, double w2) {
      const size_t i = size_t(y) * width + x;
      // Orthographic: depth is affine in screen space. Perspective: 1/depth is.
      double z;
      if (cam.perspective) {
        z = 1.0 / (w0 / a.z + w1 / b.z + w2 / c.z);
      } else {
        z = w0 * a.z + w1 * b.z + w2 * c.z;
      }
      const float zf = float(z);
      if (zf < img.depth[i]) {
        img.depth[i] = zf;
        img.face[i] = int32_t(f);
      }
    });
  }
  return img;
}

void rasterize_silhouette(const TriMesh& mesh, const Camera& cam, int width, int height, std::vector<uint8_t>& mask) {
  if (width <= 0 || height <= 0) throw std::invalid_argument("rasterize: image size must be positive");
  mask.assign(size_t(width) * height, 0);
  const std::vector<ScreenVertex> sv = project(mesh, cam, width, height);
  for (const Tri& t : mesh.faces) {
    const ScreenVertex &a = sv[t[0]], &b = sv[t[1]], &c = sv[t[2]];
    if (cam.perspective && (a.z < cam.near || b.z < cam.near || c.z < cam.near)) continue;
    scan_triangle(a, b, c, width, height, [&](int x, int y, double, double, double) { mask[size_t(y) * width + x] = 1; });
  }
}

}  // namespace genudc
