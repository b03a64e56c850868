#include "mesh_processing.h"

#include <OpenMesh/Core/Mesh/TriMesh_ArrayKernelT.hh>
#include <OpenMesh/Core/System/omstream.hh>
#include <OpenMesh/Tools/Decimater/DecimaterT.hh>
#include <OpenMesh/Tools/Decimater/ModNormalFlippingT.hh>
#include <OpenMesh/Tools/Decimater/ModQuadricT.hh>
#include <OpenMesh/Tools/Smoother/JacobiLaplaceSmootherT.hh>
#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <vector>

namespace genudc {

namespace {

struct DoubleTraits : OpenMesh::DefaultTraits {
  typedef OpenMesh::Vec3d Point;
  typedef OpenMesh::Vec3d Normal;
};
using OmMesh = OpenMesh::TriMesh_ArrayKernelT<DoubleTraits>;

// The half-edge mesh of `t` and, per OpenMesh vertex, the vertex of t it stands for (a vertex
// property, so that garbage collection keeps it with its vertex).
struct Converted {
  OmMesh m;
  OpenMesh::VPropHandleT<int> origin;
  MeshProcessStats stats;
};

void to_openmesh(const TriMesh& t, Converted& c) {
  c.m.request_vertex_status();
  c.m.request_edge_status();
  c.m.request_face_status();
  c.m.request_face_normals();
  c.m.request_vertex_normals();
  c.m.add_property(c.origin);
  std::vector<OmMesh::VertexHandle> vh;
  for (size_t v = 0; v < t.vertices.size(); ++v) {
    const Vec3d& p = t.vertices[v];
    vh.push_back(c.m.add_vertex(OmMesh::Point(p[0], p[1], p[2])));
    c.m.property(c.origin, vh.back()) = int(v);
  }
  std::vector<char> lock(t.vertices.size(), 0);
  std::vector<OmMesh::VertexHandle> copies;
  // add_face reports refused faces on omerr; they are handled here, so it stays quiet meanwhile.
  omerr().disable();
  for (const Tri& f : t.faces) {
    if (f[0] == f[1] || f[1] == f[2] || f[0] == f[2]) continue;  // degenerate by index: no face
    ++c.stats.faces_before;
    if (c.m.add_face(vh[size_t(f[0])], vh[size_t(f[1])], vh[size_t(f[2])]).is_valid()) continue;
    if (c.m.add_face(vh[size_t(f[2])], vh[size_t(f[1])], vh[size_t(f[0])]).is_valid()) {
      ++c.stats.flipped_faces;
      continue;
    }
    OmMesh::VertexHandle own[3];
    for (int k = 0; k < 3; ++k) {
      const OmMesh::Point p = c.m.point(vh[size_t(f[k])]);  // a copy: add_vertex may reallocate the points
      own[k] = c.m.add_vertex(p);
      c.m.property(c.origin, own[k]) = f[k];
      copies.push_back(own[k]);
      lock[size_t(f[k])] = 1;
    }
    c.m.add_face(own[0], own[1], own[2]);
    ++c.stats.split_faces;
  }
  omerr().enable();
  for (size_t v = 0; v < lock.size(); ++v)
    if (lock[v]) c.m.status(vh[v]).set_locked(true);
  for (const OmMesh::VertexHandle& h : copies) c.m.status(h).set_locked(true);
}

// The mesh back as a TriMesh: copies of one original vertex welded, unused vertices dropped.
TriMesh from_openmesh(const Converted& c, size_t original_vertices, const std::string& source) {
  TriMesh out;
  out.source = source;
  std::vector<int> index(original_vertices, -1);
  for (const OmMesh::FaceHandle& fh : c.m.faces()) {
    Tri tri;
    int k = 0;
    for (const OmMesh::VertexHandle& v : c.m.fv_range(fh)) {
      const int o = c.m.property(c.origin, v);
      if (index[size_t(o)] < 0) {
        const OmMesh::Point& p = c.m.point(v);
        index[size_t(o)] = int(out.vertices.size());
        out.vertices.push_back({p[0], p[1], p[2]});
      }
      tri[k++] = index[size_t(o)];
    }
    out.faces.push_back(tri);
  }
  return out;
}

// One Jacobi step of uniform-weight Laplacian motion, p += factor * (mean of the neighbours - p), on
// every vertex that is neither on a boundary nor locked (an isolated vertex counts as boundary).
void umbrella_step(OmMesh& m, double factor, std::vector<OmMesh::Point>& next) {
  next.resize(m.n_vertices());
  for (const OmMesh::VertexHandle& v : m.vertices()) {
    const OmMesh::Point& p = m.point(v);
    next[size_t(v.idx())] = p;
    if (m.is_boundary(v) || m.status(v).locked()) continue;
    OmMesh::Point sum(0, 0, 0);
    int n = 0;
    for (const OmMesh::VertexHandle& w : m.vv_range(v)) {
      sum += m.point(w);
      ++n;
    }
    next[size_t(v.idx())] = p + factor * (sum / double(n) - p);
  }
  for (const OmMesh::VertexHandle& v : m.vertices()) m.point(v) = next[size_t(v.idx())];
}

void smooth_laplace(OmMesh& m, int iterations) {
  OpenMesh::Smoother::JacobiLaplaceSmootherT<OmMesh> smoother(m);
  smoother.initialize(OpenMesh::Smoother::JacobiLaplaceSmootherT<OmMesh>::Tangential_and_Normal,
                      OpenMesh::Smoother::JacobiLaplaceSmootherT<OmMesh>::C0);
  smoother.smooth(unsigned(iterations));
}

void smooth_taubin(OmMesh& m, int iterations) {
  std::vector<OmMesh::Point> next;
  for (int it = 0; it < iterations; ++it) {
    umbrella_step(m, kTaubinLambda, next);
    umbrella_step(m, kTaubinMu, next);
  }
}

}  // namespace

MeshProcessStats halfedge_view(const TriMesh& mesh) {
  Converted c;
  to_openmesh(mesh, c);
  c.stats.faces_after = c.stats.faces_before;
  return c.stats;
}

MeshProcessStats smooth_mesh(TriMesh& mesh, int iterations, Smoothing method) {
  if (iterations < 0) throw std::invalid_argument("smooth: the iteration count must be >= 0");
  Converted c;
  to_openmesh(mesh, c);
  c.stats.faces_after = c.stats.faces_before;
  if (iterations == 0 || c.stats.faces_before == 0) return c.stats;
  if (method == Smoothing::taubin)
    smooth_taubin(c.m, iterations);
  else
    smooth_laplace(c.m, iterations);
  for (size_t v = 0; v < mesh.vertices.size(); ++v) {  // vertex v of the mesh is OpenMesh vertex v
    const OmMesh::Point& p = c.m.point(OmMesh::VertexHandle(int(v)));
    mesh.vertices[v] = {p[0], p[1], p[2]};
  }
  return c.stats;
}

MeshProcessStats decimate_mesh(TriMesh& mesh, double ratio) {
  if (!(ratio > 0 && ratio <= 1)) throw std::invalid_argument("decimate: the ratio must be in (0, 1]");
  Converted c;
  to_openmesh(mesh, c);
  const size_t target = size_t(std::llround(ratio * double(c.stats.faces_before)));
  if (ratio < 1 && c.stats.faces_before > 0) {
    c.m.update_face_normals();
    OpenMesh::Decimater::DecimaterT<OmMesh> dec(c.m);
    OpenMesh::Decimater::ModQuadricT<OmMesh>::Handle quadric;
    OpenMesh::Decimater::ModNormalFlippingT<OmMesh>::Handle no_flip;
    dec.add(quadric);
    dec.add(no_flip);
    if (!dec.initialize()) throw std::runtime_error("decimate: OpenMesh's decimater did not initialise");
    dec.decimate_to_faces(0, target);
    c.m.garbage_collection();
  }
  mesh = from_openmesh(c, mesh.vertices.size(), mesh.source);
  c.stats.faces_after = int64_t(mesh.faces.size());
  return c.stats;
}

}  // namespace genudc
