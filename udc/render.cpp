#include "render.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "png.h"
#include "raster.h"

namespace genudc {

namespace {

// The mesh moved and scaled so that the bounding-box centre of its faces is at the origin and every
// vertex a face uses lies in the unit sphere (vertices no face uses do not count: they are not drawn).
TriMesh normalized_for_view(const TriMesh& mesh) {
  TriMesh m = mesh;
  if (m.faces.empty()) return m;
  const Box3d box = face_bounds(m);
  const Vec3d c = {(box.lo[0] + box.hi[0]) / 2, (box.lo[1] + box.hi[1]) / 2, (box.lo[2] + box.hi[2]) / 2};
  double r = 0;
  for (const Tri& t : m.faces)
    for (int32_t i : t) {
      const Vec3d& v = m.vertices[size_t(i)];
      r = std::max(r, std::sqrt((v[0] - c[0]) * (v[0] - c[0]) + (v[1] - c[1]) * (v[1] - c[1]) + (v[2] - c[2]) * (v[2] - c[2])));
    }
  const double s = r > 0 ? 1.0 / r : 1.0;
  for (Vec3d& v : m.vertices)
    for (int k = 0; k < 3; ++k) v[k] = (v[k] - c[k]) * s;
  return m;
}

Vec3d unit_normal(const TriMesh& m, const Tri& t) {
  const Vec3d &a = m.vertices[t[0]], &b = m.vertices[t[1]], &c = m.vertices[t[2]];
  const double u[3] = {b[0] - a[0], b[1] - a[1], b[2] - a[2]}, v[3] = {c[0] - a[0], c[1] - a[1], c[2] - a[2]};
  Vec3d n = {u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0]};
  const double len = std::sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]);
  if (len > 0)
    for (double& x : n) x /= len;
  return n;
}

}  // namespace

RgbImage render_mesh(const TriMesh& mesh, int px) {
  if (px <= 0 || px > 8192) throw std::invalid_argument("render: image size must be in 1..8192");
  RgbImage out;
  out.width = out.height = px;
  out.rgb.assign(size_t(px) * px * 3, 255);
  if (mesh.faces.empty()) return out;
  const TriMesh m = normalized_for_view(mesh);
  Camera cam;
  cam.perspective = true;
  cam.fov_y_deg = 32;
  const double dir[3] = {0.55, 0.45, 0.70};  // from the front-right, above
  const double dist = 1.05 / std::sin(cam.fov_y_deg * M_PI / 360.0);
  const double dn = std::sqrt(dir[0] * dir[0] + dir[1] * dir[1] + dir[2] * dir[2]);
  cam.eye = {dir[0] / dn * dist, dir[1] / dn * dist, dir[2] / dn * dist};
  const int ss = 2;  // supersampling factor per axis
  const RasterImage img = rasterize(m, cam, px * ss, px * ss);
  std::vector<Vec3d> normals(m.faces.size());
  for (size_t f = 0; f < m.faces.size(); ++f) normals[f] = unit_normal(m, m.faces[f]);
  // Lights: a key light near the camera and a fill light from the upper left; two-sided.
  const Vec3d key = {0.48, 0.62, 0.62}, fill = {-0.6, 0.7, 0.2};
  const double base[3] = {0.62, 0.70, 0.85};
  std::vector<double> acc(size_t(px) * px * 3, 0.0);
  for (int y = 0; y < px * ss; ++y)
    for (int x = 0; x < px * ss; ++x) {
      const int32_t f = img.face[size_t(y) * img.width + x];
      double c[3] = {1, 1, 1};
      if (f >= 0) {
        const Vec3d& n = normals[f];
        const double nk = std::fabs(n[0] * key[0] + n[1] * key[1] + n[2] * key[2]) / 1.0;
        const double nf = std::fabs(n[0] * fill[0] + n[1] * fill[1] + n[2] * fill[2]) / 0.943;
        const double light = 0.18 + 0.67 * nk + 0.2 * nf;
        for (int k = 0; k < 3; ++k) c[k] = std::min(1.0, base[k] * light);
      }
      double* a = &acc[(size_t(y / ss) * px + x / ss) * 3];
      for (int k = 0; k < 3; ++k) a[k] += c[k];
    }
  for (size_t i = 0; i < acc.size(); ++i)
    out.rgb[i] = uint8_t(std::lround(std::clamp(acc[i] / (ss * ss), 0.0, 1.0) * 255));
  return out;
}

RgbImage render_grid_image(const std::vector<TriMesh>& meshes, int cols, int rows, int cell_px) {
  if (cols <= 0) throw std::invalid_argument("render grid: cols must be positive");
  if (rows <= 0) rows = std::max<int>(1, int((meshes.size() + cols - 1) / cols));
  if (meshes.size() > size_t(cols) * rows)
    throw std::invalid_argument("render grid: " + std::to_string(meshes.size()) + " meshes do not fit in a " +
                                std::to_string(cols) + "x" + std::to_string(rows) + " grid");
  RgbImage out;
  out.width = cols * cell_px;
  out.height = rows * cell_px;
  out.rgb.assign(size_t(out.width) * out.height * 3, 255);
  for (size_t i = 0; i < meshes.size(); ++i) {
    const RgbImage cell = render_mesh(meshes[i], cell_px);
    const int cx = int(i % cols) * cell_px, cy = int(i / cols) * cell_px;
    for (int y = 0; y < cell_px; ++y)
      std::copy_n(&cell.rgb[size_t(y) * cell_px * 3], cell_px * 3, &out.rgb[(size_t(cy + y) * out.width + cx) * 3]);
  }
  return out;
}

void render_grid(const std::vector<TriMesh>& meshes, int cols, int cell_px, const std::string& png_path) {
  const RgbImage img = render_grid_image(meshes, cols, 0, cell_px);
  write_png(png_path, img.width, img.height, 3, img.rgb.data());
}

}  // namespace genudc
