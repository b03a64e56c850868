#include "lfd.h"

#include <algorithm>
#include <cmath>
#include <complex>
#include <limits>
#include <stdexcept>

#include "pointcloud.h"
#include "tensor/progress.h"
#include "tensor/rng.h"
#include "udc/raster.h"

namespace genudc {

namespace {

using Mat3 = std::array<double, 9>;

Vec3d mul(const Mat3& m, const Vec3d& v) {
  return {m[0] * v[0] + m[1] * v[1] + m[2] * v[2], m[3] * v[0] + m[4] * v[1] + m[5] * v[2],
          m[6] * v[0] + m[7] * v[1] + m[8] * v[2]};
}
double dot(const Vec3d& a, const Vec3d& b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }
Vec3d cross(const Vec3d& a, const Vec3d& b) {
  return {a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]};
}
Vec3d unit(const Vec3d& a) {
  const double n = std::sqrt(dot(a, a));
  return {a[0] / n, a[1] / n, a[2] / n};
}

// ---- Dodecahedron geometry ------------------------------------------------------------------------

struct Dodecahedron {
  std::vector<Vec3d> vertices;          // 20 unit vectors
  std::vector<int> class_of;            // vertex -> view (antipodal pair) 0..9
  std::vector<Vec3d> views;             // 10 representatives
  std::vector<Mat3> rotations;          // the 60 rotations mapping the vertex set onto itself
  std::vector<std::array<int, kLfdViews>> perms;
};

int find_vertex(const std::vector<Vec3d>& vs, const Vec3d& p) {
  for (size_t i = 0; i < vs.size(); ++i)
    if (dot(vs[i], p) > 1 - 1e-9) return int(i);
  return -1;
}

// Orthonormal frame (columns e0 = a, e1 = b's component orthogonal to a, e2 = e0 x e1).
Mat3 frame(const Vec3d& a, const Vec3d& b) {
  const Vec3d e0 = unit(a);
  const double d = dot(b, e0);
  const Vec3d e1 = unit({b[0] - d * e0[0], b[1] - d * e0[1], b[2] - d * e0[2]});
  const Vec3d e2 = cross(e0, e1);
  return {e0[0], e1[0], e2[0], e0[1], e1[1], e2[1], e0[2], e1[2], e2[2]};
}

Mat3 mul_transpose(const Mat3& a, const Mat3& b) {  // a * b^T
  Mat3 r{};
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j)
      for (int k = 0; k < 3; ++k) r[i * 3 + j] += a[i * 3 + k] * b[j * 3 + k];
  return r;
}

const Dodecahedron& dodecahedron() {
  static const Dodecahedron d = [] {
    Dodecahedron d;
    const double phi = (1 + std::sqrt(5.0)) / 2, ip = 1 / phi;
    for (int s = 0; s < 8; ++s) d.vertices.push_back(unit({s & 1 ? -1.0 : 1.0, s & 2 ? -1.0 : 1.0, s & 4 ? -1.0 : 1.0}));
    for (int s = 0; s < 4; ++s) {
      const double a = s & 1 ? -1 : 1, b = s & 2 ? -1 : 1;
      d.vertices.push_back(unit({0, a * ip, b * phi}));
      d.vertices.push_back(unit({a * ip, b * phi, 0}));
      d.vertices.push_back(unit({a * phi, 0, b * ip}));
    }
    d.class_of.assign(20, -1);
    for (int i = 0; i < 20; ++i) {
      if (d.class_of[i] >= 0) continue;
      const Vec3d& v = d.vertices[i];
      d.class_of[i] = int(d.views.size());
      d.class_of[find_vertex(d.vertices, {-v[0], -v[1], -v[2]})] = int(d.views.size());
      d.views.push_back(v);
    }
    // Rotations: send vertex 0 and its neighbour n0 to any vertex and any of its neighbours.
    auto neighbours = [&](int i) {
      double best = -2;
      for (int j = 0; j < 20; ++j)
        if (j != i) best = std::max(best, dot(d.vertices[i], d.vertices[j]));
      std::vector<int> n;
      for (int j = 0; j < 20; ++j)
        if (j != i && dot(d.vertices[i], d.vertices[j]) > best - 1e-9) n.push_back(j);
      return n;
    };
    const int n0 = neighbours(0)[0];
    const Mat3 from = frame(d.vertices[0], d.vertices[n0]);
    for (int i = 0; i < 20; ++i)
      for (int j : neighbours(i)) {
        const Mat3 r = mul_transpose(frame(d.vertices[i], d.vertices[j]), from);
        std::array<int, kLfdViews> perm{};
        bool ok = true;
        for (int v = 0; v < kLfdViews && ok; ++v) {
          const int w = find_vertex(d.vertices, mul(r, d.views[v]));
          ok = w >= 0;
          if (ok) perm[v] = d.class_of[w];
        }
        for (const Vec3d& v : d.vertices) ok = ok && find_vertex(d.vertices, mul(r, v)) >= 0;
        if (ok) {
          d.rotations.push_back(r);
          d.perms.push_back(perm);
        }
      }
    if (d.rotations.size() != 60) throw std::logic_error("lfd: dodecahedron rotation group is not of order 60");
    return d;
  }();
  return d;
}

// Fixed rotations of the 10 light fields: identity, then seeded uniform random rotations.
const std::vector<Mat3>& light_field_rotations() {
  static const std::vector<Mat3> rs = [] {
    std::vector<Mat3> rs = {{1, 0, 0, 0, 1, 0, 0, 0, 1}};
    Rng rng(0x4c4644);  // "LFD"
    while (int(rs.size()) < kLfdLightFields) rs.push_back(random_rotation(rng));
    return rs;
  }();
  return rs;
}

// ---- Per-view features ------------------------------------------------------------------------------

constexpr int kArtGrid = 101;  // ART on a 101 x 101 grid over the image (as the original's LUT)
constexpr int kArtRadial = 3, kArtAngular = 12, kArtBasis = kArtRadial * kArtAngular;  // 36 = F_00 + 35

// The image (px x px) is averaged into a 101 x 101 grid of cells; each cell's basis values are taken
// at the centroid of its own pixels (so the cells stay centred whatever px is).
struct ArtLut {
  int px = 0;
  std::vector<int> cell_of_coord;  // (px,): pixel coordinate -> cell coordinate
  std::vector<float> inv_count;    // (101 * 101,): 1 / pixels per cell
  std::vector<int> cell;           // in-disc cells
  std::vector<float> basis;        // (cells, 36, 2): R_n(rho) * exp(-i m theta), k = n * 12 + m
};

ArtLut make_art_lut(int px) {
  ArtLut l;
  l.px = px;
  std::vector<double> centre(kArtGrid, 0.0), count(kArtGrid, 0.0);
  for (int x = 0; x < px; ++x) {
    const int c = int(int64_t(x) * kArtGrid / px);
    l.cell_of_coord.push_back(c);
    centre[c] += (x + 0.5) / (px / 2.0) - 1;
    count[c] += 1;
  }
  l.inv_count.assign(kArtGrid * kArtGrid, 0.f);
  for (int cy = 0; cy < kArtGrid; ++cy)
    for (int cx = 0; cx < kArtGrid; ++cx) {
      if (count[cx] == 0 || count[cy] == 0) continue;
      l.inv_count[cy * kArtGrid + cx] = float(1.0 / (count[cx] * count[cy]));
      const double u = centre[cx] / count[cx], v = centre[cy] / count[cy];
      const double rho = std::sqrt(u * u + v * v);
      if (rho > 1) continue;
      const double theta = std::atan2(v, u);
      l.cell.push_back(cy * kArtGrid + cx);
      for (int n = 0; n < kArtRadial; ++n)
        for (int m = 0; m < kArtAngular; ++m) {
          const double r = n == 0 ? 1.0 : 2 * std::cos(M_PI * n * rho);
          l.basis.push_back(float(r * std::cos(m * theta)));
          l.basis.push_back(float(-r * std::sin(m * theta)));
        }
    }
  return l;
}

const ArtLut& art_lut(int px) {
  thread_local ArtLut lut;
  if (lut.px != px) lut = make_art_lut(px);
  return lut;
}

// Outer contour of a connected region (8-connectivity), Moore-neighbour tracing with Jacob's stop.
std::vector<std::array<int, 2>> trace_contour(const std::vector<int>& label, int want, int px, int sx, int sy) {
  static const int dx[8] = {1, 1, 0, -1, -1, -1, 0, 1}, dy[8] = {0, 1, 1, 1, 0, -1, -1, -1};  // E SE S SW W NW N NE
  auto in = [&](int x, int y) { return x >= 0 && y >= 0 && x < px && y < px && label[size_t(y) * px + x] == want; };
  auto dir_of = [&](int ox, int oy) {
    for (int k = 0; k < 8; ++k)
      if (dx[k] == ox && dy[k] == oy) return k;
    return 0;
  };
  std::vector<std::array<int, 2>> contour = {{sx, sy}};
  int x = sx, y = sy, back = 4;  // the start is the first pixel in raster order: its west is outside
  int first_dir = -1;
  for (size_t guard = 0; guard < size_t(8) * px * px; ++guard) {
    int d = -1;
    for (int k = 1; k <= 8; ++k) {
      const int c = (back + k) % 8;
      if (in(x + dx[c], y + dy[c])) {
        d = c;
        break;
      }
    }
    if (d < 0) break;  // a single pixel
    if (x == sx && y == sy) {
      if (first_dir < 0) first_dir = d;
      else if (d == first_dir) break;
    }
    const int prev = (d + 7) % 8;  // the last outside neighbour checked before d
    const int nx = x + dx[d], ny = y + dy[d];
    back = dir_of(x + dx[prev] - nx, y + dy[prev] - ny);
    x = nx;
    y = ny;
    if (!(x == sx && y == sy)) contour.push_back({x, y});
  }
  return contour;
}

}  // namespace

ViewFeatures silhouette_features(const std::vector<uint8_t>& mask, int px) {
  if (px <= 0 || mask.size() != size_t(px) * px) throw std::invalid_argument("lfd: mask must be px x px");
  ViewFeatures f;
  // Moments of the whole silhouette.
  double area = 0, mx = 0, my = 0;
  for (int y = 0; y < px; ++y)
    for (int x = 0; x < px; ++x)
      if (mask[size_t(y) * px + x]) {
        area += 1;
        mx += x + 0.5;
        my += y + 0.5;
      }
  if (area == 0) return f;
  mx /= area;
  my /= area;
  double m20 = 0, m02 = 0, m11 = 0;
  for (int y = 0; y < px; ++y)
    for (int x = 0; x < px; ++x)
      if (mask[size_t(y) * px + x]) {
        const double u = x + 0.5 - mx, v = y + 0.5 - my;
        m20 += u * u;
        m02 += v * v;
        m11 += u * v;
      }
  const double tr = m20 + m02, disc = std::sqrt((m20 - m02) * (m20 - m02) + 4 * m11 * m11);
  const double l1 = (tr + disc) / 2, l2 = (tr - disc) / 2;
  f.eccentricity = l1 > 0 ? float(std::clamp(l2 / l1, 0.0, 1.0)) : 1.f;

  // ART on the 101 x 101 coverage grid.
  const ArtLut& lut = art_lut(px);
  std::vector<float> cover(kArtGrid * kArtGrid, 0.f);
  for (int y = 0; y < px; ++y) {
    float* row = &cover[size_t(lut.cell_of_coord[y]) * kArtGrid];
    for (int x = 0; x < px; ++x) row[lut.cell_of_coord[x]] += mask[size_t(y) * px + x];
  }
  float acc[2 * kArtBasis] = {};  // float: the loop below vectorises
  for (size_t i = 0; i < lut.cell.size(); ++i) {
    const float v = cover[lut.cell[i]];
    if (v == 0) continue;
    const float w = v * lut.inv_count[lut.cell[i]];
    const float* b = &lut.basis[i * 2 * kArtBasis];
    for (int k = 0; k < 2 * kArtBasis; ++k) acc[k] += w * b[k];
  }
  const double f00 = acc[0];  // the normaliser (covered area of the disc)
  for (int k = 1; k < kArtBasis; ++k) f.art[k - 1] = f00 > 0 ? float(std::hypot(acc[2 * k], acc[2 * k + 1]) / f00) : 0.f;

  // Largest 8-connected region: contour, circularity, Fourier descriptor.
  std::vector<int> label(mask.size(), -1);
  int best_label = -1, best_size = 0, best_x = 0, best_y = 0, next_label = 0;
  std::vector<int> stack;
  for (int y = 0; y < px; ++y)
    for (int x = 0; x < px; ++x) {
      if (!mask[size_t(y) * px + x] || label[size_t(y) * px + x] >= 0) continue;
      const int l = next_label++;
      int size = 0;
      stack.assign(1, y * px + x);
      label[size_t(y) * px + x] = l;
      while (!stack.empty()) {
        const int p = stack.back();
        stack.pop_back();
        ++size;
        const int py = p / px, pxx = p % px;
        for (int oy = -1; oy <= 1; ++oy)
          for (int ox = -1; ox <= 1; ++ox) {
            const int qx = pxx + ox, qy = py + oy;
            if (qx < 0 || qy < 0 || qx >= px || qy >= px) continue;
            const size_t q = size_t(qy) * px + qx;
            if (mask[q] && label[q] < 0) {
              label[q] = l;
              stack.push_back(int(q));
            }
          }
      }
      if (size > best_size) {
        best_size = size;
        best_label = l;
        best_x = x;
        best_y = y;
      }
    }
  const std::vector<std::array<int, 2>> contour = trace_contour(label, best_label, px, best_x, best_y);
  const size_t nc = contour.size();
  double perimeter = 0;
  std::vector<double> cum(nc + 1, 0.0);
  for (size_t i = 0; i < nc; ++i) {
    const auto& a = contour[i];
    const auto& b = contour[(i + 1) % nc];
    perimeter += std::hypot(double(b[0] - a[0]), double(b[1] - a[1]));
    cum[i + 1] = perimeter;
  }
  f.circularity = perimeter > 0 ? float(std::min(1.0, 4 * M_PI * best_size / (perimeter * perimeter))) : 0.f;
  if (nc >= 3 && perimeter > 0) {
    double cx = 0, cy = 0;  // centroid of the region
    for (int y = 0; y < px; ++y)
      for (int x = 0; x < px; ++x)
        if (label[size_t(y) * px + x] == best_label) {
          cx += x;
          cy += y;
        }
    cx /= best_size;
    cy /= best_size;
    const int ns = 128;  // centroid distance resampled at equal arc length
    std::vector<double> r(ns);
    size_t seg = 0;
    for (int s = 0; s < ns; ++s) {
      const double t = perimeter * s / ns;
      while (seg + 1 < nc && cum[seg + 1] <= t) ++seg;
      const auto& a = contour[seg];
      const auto& b = contour[(seg + 1) % nc];
      const double len = cum[seg + 1] - cum[seg], w = len > 0 ? (t - cum[seg]) / len : 0;
      const double x = a[0] + w * (b[0] - a[0]), y = a[1] + w * (b[1] - a[1]);
      r[s] = std::hypot(x - cx, y - cy);
    }
    double f0 = 0;
    for (double v : r) f0 += v;
    for (int k = 1; k <= kLfdFourier; ++k) {
      std::complex<double> c = 0;
      for (int s = 0; s < ns; ++s) c += r[s] * std::polar(1.0, -2 * M_PI * k * s / ns);
      f.fourier[k - 1] = f0 > 0 ? float(std::abs(c) / f0) : 0.f;
    }
  }
  return f;
}

std::vector<Vec3d> lfd_view_directions(int lf) {
  if (lf < 0 || lf >= kLfdLightFields) throw std::out_of_range("lfd: light field index");
  std::vector<Vec3d> out;
  for (const Vec3d& v : dodecahedron().views) out.push_back(mul(light_field_rotations()[lf], v));
  return out;
}

const std::vector<std::array<int, kLfdViews>>& lfd_rotation_permutations() { return dodecahedron().perms; }
const std::vector<std::array<double, 9>>& lfd_dodecahedron_rotations() { return dodecahedron().rotations; }
std::array<double, 9> lfd_light_field_rotation(int lf) { return light_field_rotations().at(lf); }

namespace {

int16_t quantize(float v, float scale) { return int16_t(std::lround(std::clamp(v * scale, 0.f, 255.f))); }

// Centroid of the surface (area-weighted) and farthest-vertex radius: both rotation-equivariant.
TriMesh normalized_for_lfd(const TriMesh& mesh) {
  double c[3] = {0, 0, 0}, total = 0;
  for (const Tri& t : mesh.faces) {
    const Vec3d &a = mesh.vertices[t[0]], &b = mesh.vertices[t[1]], &d = mesh.vertices[t[2]];
    const Vec3d n = cross({b[0] - a[0], b[1] - a[1], b[2] - a[2]}, {d[0] - a[0], d[1] - a[1], d[2] - a[2]});
    const double area = std::sqrt(dot(n, n)) / 2;
    for (int k = 0; k < 3; ++k) c[k] += area * (a[k] + b[k] + d[k]) / 3;
    total += area;
  }
  if (!(total > 0)) throw std::invalid_argument(mesh.source + ": mesh has zero surface area (LFD)");
  for (double& v : c) v /= total;
  TriMesh m = mesh;
  double r = 0;
  for (const Tri& t : m.faces)
    for (int k = 0; k < 3; ++k) {
      const Vec3d& v = mesh.vertices[t[k]];
      r = std::max(r, std::sqrt((v[0] - c[0]) * (v[0] - c[0]) + (v[1] - c[1]) * (v[1] - c[1]) + (v[2] - c[2]) * (v[2] - c[2])));
    }
  for (Vec3d& v : m.vertices)
    for (int k = 0; k < 3; ++k) v[k] = (v[k] - c[k]) / r;
  return m;
}

}  // namespace

LfdDescriptor lfd_descriptor(const TriMesh& mesh, const LfdOptions& opt) {
  if (opt.image_px < 16) throw std::invalid_argument("lfd: image_px must be >= 16");
  const TriMesh m = normalized_for_lfd(mesh);
  LfdDescriptor d;
  d.q.assign(size_t(kLfdLightFields) * kLfdViews * kLfdFeatures, 0);
  std::vector<uint8_t> mask;
  for (int lf = 0; lf < kLfdLightFields; ++lf) {
    const std::vector<Vec3d> dirs = lfd_view_directions(lf);
    for (int v = 0; v < kLfdViews; ++v) {
      Camera cam;
      const Vec3d& dir = dirs[v];
      cam.eye = {2 * dir[0], 2 * dir[1], 2 * dir[2]};
      cam.up = std::abs(dir[1]) < 0.9 ? Vec3d{0, 1, 0} : Vec3d{1, 0, 0};
      cam.half_height = 1.0;
      rasterize_silhouette(m, cam, opt.image_px, opt.image_px, mask);
      const ViewFeatures f = silhouette_features(mask, opt.image_px);
      int16_t* q = &d.q[(size_t(lf) * kLfdViews + v) * kLfdFeatures];
      for (int k = 0; k < kLfdArt; ++k) q[k] = quantize(f.art[k], 127.5f);  // |F_nm| / F_00 <= 2
      for (int k = 0; k < kLfdFourier; ++k) q[kLfdArt + k] = int16_t(2 * quantize(f.fourier[k], 255));
      q[kLfdArt + kLfdFourier] = quantize(f.eccentricity, 255);
      q[kLfdArt + kLfdFourier + 1] = int16_t(2 * quantize(f.circularity, 255));
    }
  }
  return d;
}

double lfd_distance(const LfdDescriptor& a, const LfdDescriptor& b) {
  const size_t need = size_t(kLfdLightFields) * kLfdViews * kLfdFeatures;
  if (a.q.size() != need || b.q.size() != need) throw std::invalid_argument("lfd: bad descriptor");
  const auto& perms = dodecahedron().perms;
  int best = std::numeric_limits<int>::max();
  int cost[kLfdViews][kLfdViews];
  for (int i = 0; i < kLfdLightFields; ++i)
    for (int j = 0; j < kLfdLightFields; ++j) {
      for (int v = 0; v < kLfdViews; ++v)
        for (int w = 0; w < kLfdViews; ++w) {
          const int16_t* p = &a.q[(size_t(i) * kLfdViews + v) * kLfdFeatures];
          const int16_t* q = &b.q[(size_t(j) * kLfdViews + w) * kLfdFeatures];
          int s = 0;
          for (int k = 0; k < kLfdFeatures; ++k) s += std::abs(int(p[k]) - int(q[k]));
          cost[v][w] = s;
        }
      for (const auto& perm : perms) {
        int s = 0;
        for (int v = 0; v < kLfdViews; ++v) s += cost[v][perm[v]];
        best = std::min(best, s);
      }
    }
  return double(best);
}

std::vector<LfdDescriptor> lfd_descriptors(const std::vector<TriMesh>& meshes, const LfdOptions& opt, Progress* progress) {
  std::vector<LfdDescriptor> out(meshes.size());
  std::string error;
#pragma omp parallel for schedule(static)
  for (long long i = 0; i < (long long)meshes.size(); ++i) {
    try {
      out[i] = lfd_descriptor(meshes[i], opt);
    } catch (const std::exception& e) {
#pragma omp critical(genudc_lfd_error)
      if (error.empty()) error = e.what();
    }
    if (progress) progress->tick();
  }
  if (!error.empty()) throw std::runtime_error(error);
  return out;
}

std::vector<double> lfd_matrix(const std::vector<LfdDescriptor>& a, const std::vector<LfdDescriptor>& b, bool same_set,
                               Progress* progress) {
  return pairwise_matrix(int(a.size()), int(b.size()), same_set, [&](int i, int j) { return lfd_distance(a[i], b[j]); },
                         progress);
}

}  // namespace genudc
