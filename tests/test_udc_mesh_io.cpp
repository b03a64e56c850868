// Mesh reading/writing (udc/mesh_io.h): real meshes against counts taken from the files themselves,
// every format and variant, bit-exact write/read round trips, and bad input with clear errors.
#include <catch2/catch.hpp>
#include <cmath>
#include <cstring>
#include <fstream>
#include <sstream>

#include "tensor/fileio.h"
#include "udc/mesh_io.h"
#include "udc_test_util.h"

using namespace genudc;
using udc_test::TempDir;

namespace {

// Independent counts from the file text: triangles after fan triangulation and vertices.
struct FileCounts {
  int64_t vertices = -1, triangles = -1;
};

FileCounts count_in_file(const std::string& path) {
  const std::string ext = file_extension(path);
  const std::string text = read_file_text(path);
  FileCounts c;
  if (ext == "obj") {
    std::istringstream in(text);
    std::string line;
    c.vertices = c.triangles = 0;
    while (std::getline(in, line)) {
      std::istringstream ls(line);
      std::string key, w;
      ls >> key;
      if (key == "v") ++c.vertices;
      if (key == "f") {
        int n = 0;
        while (ls >> w) ++n;
        c.triangles += std::max(n - 2, 0);
      }
    }
  } else if (ext == "off") {
    std::istringstream in(text);
    std::string magic;
    int64_t nv, nf, ne;
    in >> magic >> nv >> nf >> ne;
    std::string line;
    int64_t seen = 0;
    c.vertices = nv;
    c.triangles = 0;
    while (seen < nv + nf && std::getline(in, line)) {
      std::istringstream ls(line);
      double first;
      if (!(ls >> first)) continue;
      if (seen >= nv) c.triangles += std::max<int64_t>(int64_t(first) - 2, 0);
      ++seen;
    }
  } else if (ext == "stl") {
    if (text.compare(0, 5, "solid") == 0 && text.find("endfacet") != std::string::npos) {
      c.triangles = 0;
      for (size_t p = text.find("endfacet"); p != std::string::npos; p = text.find("endfacet", p + 1)) ++c.triangles;
    } else {
      uint32_t n;
      std::memcpy(&n, text.data() + 80, 4);
      c.triangles = n;
    }
  }
  return c;
}

std::string error_of(const std::string& path) {
  try {
    read_mesh(path);
  } catch (const FileError& e) {
    return e.what();
  }
  return "";
}

}  // namespace

TEST_CASE("mesh_io: every bundled mesh reads with the face count of its file", "[udc][mesh_io]") {
  const auto files = udc_test::bundled_meshes();
  REQUIRE(files.size() >= 20);
  for (const std::string& f : files) {
    INFO(f);
    const TriMesh m = read_mesh(f);
    const FileCounts c = count_in_file(f);
    REQUIRE(int64_t(m.faces.size()) == c.triangles);
    if (c.vertices >= 0) REQUIRE(int64_t(m.vertices.size()) == c.vertices);
    REQUIRE(m.source == f);
  }
}

TEST_CASE("mesh_io: binary STL is welded by exact position", "[udc][mesh_io]") {
  const TriMesh m = read_mesh(udc_test::mesh_dir() + "/assimp_3DSMaxExport.STL");
  REQUIRE(m.faces.size() == 2000);
  REQUIRE(m.vertices.size() < 3 * m.faces.size() / 2);  // welded, far fewer than 3 per face
  // No two vertices share a position.
  std::vector<Vec3d> v = m.vertices;
  std::sort(v.begin(), v.end());
  REQUIRE(std::adjacent_find(v.begin(), v.end()) == v.end());
}

TEST_CASE("mesh_io: polygons are fan-triangulated, OBJ index forms and OFF trailing colours", "[udc][mesh_io]") {
  TempDir d;
  // A quad with v/vt/vn and a negative (relative) pentagon.
  const std::string obj = d.write("poly.obj",
                                  "# test\nmtllib none.mtl\nv 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nvt 0 0\nvn 0 0 1\n"
                                  "f 1/1/1 2/1/1 3//1 4\nv 0 0 1\nv 1 0 1\nv 1 1 1\nv 0 1 1\nv 0.5 0.5 2\n"
                                  "f -5 -4 -3 -2 -1\n");
  TriMesh m = read_mesh(obj);
  REQUIRE(m.vertices.size() == 9);
  REQUIRE(m.faces.size() == 2 + 3);
  REQUIRE(m.faces[0] == Tri{0, 1, 2});
  REQUIRE(m.faces[1] == Tri{0, 2, 3});
  REQUIRE(m.faces[2] == Tri{4, 5, 6});
  REQUIRE(m.faces[4] == Tri{4, 7, 8});
  // OFF with colours after every face (the file OpenMesh stops reading after one face).
  const std::string off = d.write("col.off",
                                  "\nOFF\n# comment\n4 2 0\n\n0 0 0\n1 0 0\n1 1 0\n0 1 0\n"
                                  "3 0 1 2 0.1 0.2 0.3\n3 0 2 3 0.4 0.5 0.6 1.0\n");
  m = read_mesh(off);
  REQUIRE(m.faces.size() == 2);
  REQUIRE(m.faces[1] == Tri{0, 2, 3});
  // Counts on the header line, COFF with vertex colours.
  m = read_mesh(d.write("c.off", "COFF 3 1 0\n0 0 0 255 0 0 255\n1 0 0 0 255 0 255\n0 1 0 0 0 255 255\n3 0 1 2\n"));
  REQUIRE(m.faces.size() == 1);
  REQUIRE(m.vertices[1] == Vec3d{1, 0, 0});
}

TEST_CASE("mesh_io: non-manifold and degenerate faces are kept as written", "[udc][mesh_io]") {
  TempDir d;
  // Three triangles on one edge (non-manifold), a duplicate triangle and a degenerate one.
  const std::string obj = d.write("nm.obj",
                                  "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 -1 0\nv 0 0 1\n"
                                  "f 1 2 3\nf 1 2 4\nf 1 2 5\nf 1 2 3\nf 1 1 2\n");
  const TriMesh m = read_mesh(obj);
  REQUIRE(m.faces.size() == 5);
  REQUIRE(m.faces[3] == m.faces[0]);
  REQUIRE(m.faces[4] == Tri{0, 0, 1});
}

TEST_CASE("mesh_io: PLY ascii, binary little and big endian, extra elements", "[udc][mesh_io]") {
  TempDir d;
  const std::string ascii = d.write("a.ply",
                                    "ply\nformat ascii 1.0\ncomment hi\nelement vertex 4\nproperty float x\n"
                                    "property float y\nproperty float z\nproperty uchar red\nelement face 1\n"
                                    "property list uchar int vertex_indices\nelement edge 1\nproperty int a\n"
                                    "property int b\nend_header\n0 0 0 1\n1 0 0 2\n1 1 0 3\n0 1 0 4\n4 0 1 2 3\n0 1\n");
  TriMesh m = read_mesh(ascii);
  REQUIRE(m.vertices.size() == 4);
  REQUIRE(m.faces.size() == 2);
  REQUIRE(m.faces[1] == Tri{0, 2, 3});
  // Big endian: float xyz, list uchar uint.
  std::string be = "ply\nformat binary_big_endian 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
                   "property float z\nelement face 1\nproperty list uchar uint vertex_index\nend_header\n";
  auto put_be = [&](const void* p, size_t n) {
    const char* c = static_cast<const char*>(p);
    for (size_t i = 0; i < n; ++i) be += c[n - 1 - i];
  };
  const float coords[9] = {0, 0, 0, 2.5f, 0, 0, 0, -3.25f, 1};
  for (float f : coords) put_be(&f, 4);
  be += char(3);
  for (uint32_t i : {2u, 1u, 0u}) put_be(&i, 4);
  m = read_mesh(d.write("be.ply", be));
  REQUIRE(m.vertices[1] == Vec3d{2.5, 0, 0});
  REQUIRE(m.vertices[2] == Vec3d{0, -3.25, 1});
  REQUIRE(m.faces[0] == Tri{2, 1, 0});
}

TEST_CASE("mesh_io: written OBJ and PLY read back bit-exactly", "[udc][mesh_io]") {
  TempDir d;
  TriMesh m = read_mesh(udc_test::mesh_dir() + "/cgal_cow.off");
  m.vertices[0] = {0.1 + 1e-17, -1.0 / 3.0, 1e-300};  // awkward doubles
  m.vertices[1] = {123456789.123456789, -0.0, 5e-324};
  for (const std::string ext : {"obj", "ply"}) {
    const std::string p = d.file("out." + ext);
    write_mesh(p, m);
    const TriMesh r = read_mesh(p);
    REQUIRE(r.vertices == m.vertices);
    REQUIRE(r.faces == m.faces);
  }
  REQUIRE_THROWS_WITH(write_mesh(d.file("x.stl"), m), Catch::Contains("x.stl") && Catch::Contains("cannot write"));
}

TEST_CASE("mesh_io: bad input gives one clear error naming the file", "[udc][mesh_io]") {
  TempDir d;
  struct Case {
    std::string name, bytes, expect;
  };
  std::string stl_trunc(84, '\0');
  const uint32_t ten = 10;
  std::memcpy(&stl_trunc[80], &ten, 4);
  stl_trunc += std::string(50 * 9 + 7, '\0');
  const std::vector<Case> cases = {
      {"empty.obj", "", "empty file"},
      {"empty.stl", "", "empty file"},
      {"noface.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\n", "no faces"},
      {"nothing.obj", "# only a comment\n", "no vertices and no faces"},
      {"nan.obj", "v 0 0 nan\nv 1 0 0\nv 0 1 0\nf 1 2 3\n", "NaN or infinite"},
      {"inf.off", "OFF\n3 1 0\n0 0 0\ninf 0 0\n0 1 0\n3 0 1 2\n", "NaN or infinite"},
      {"huge.obj", "v 0 0 1e30\nv 1 0 0\nv 0 1 0\nf 1 2 3\n", "exceeds 1e15"},
      {"range.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 4\n", "out of range"},
      {"range_neg.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 -4\n", "out of range"},
      {"range.off", "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 3\n", "out of range"},
      {"trunc.off", "OFF\n3 2 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n", "header says 2 faces, found 1"},
      {"truncv.off", "OFF\n4 1 0\n0 0 0\n1 0 0\n", "header says 4 vertices, found 2"},
      {"notoff.off", "PLY\n3 1 0\n", "not an OFF file"},
      {"trunc.stl", stl_trunc, "truncated binary STL: header says 10 triangles"},
      {"short.stl", std::string(40, 'x'), "truncated binary STL"},
      {"trunc_ascii.stl", "solid x\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\n", "incomplete"},
      {"badnum.obj", "v 0 0 abc\n", "bad vertex coordinate 'abc'"},
      {"badidx.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 x\n", "bad face index"},
      {"line_only.obj", "v 0 0 0\nv 1 0 0\nf 1 2\n", "no faces"},
      {"line_range.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\nf 1 9\n", "out of range"},
      {"trunc.ply", "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\n", "no end_header"},
      {"truncdata.ply",
       "ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
       "property float z\nend_header\n0123456789",
       "truncated binary PLY"},
      {"range.ply",
       "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
       "element face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n0 1 0\n3 0 1 7\n",
       "out of range"},
      {"mesh.xyz", "1 2 3\n", "unknown mesh extension"},
  };
  for (const Case& c : cases) {
    INFO(c.name);
    const std::string p = d.write(c.name, c.bytes);
    const std::string err = error_of(p);
    REQUIRE(err.rfind(p + ": ", 0) == 0);  // "<path>: <problem>"
    REQUIRE_THAT(err, Catch::Contains(c.expect));
    REQUIRE(err.find('\n') == std::string::npos);
  }
  REQUIRE_THAT(error_of(d.file("missing.obj")), Catch::Contains("missing.obj") && Catch::Contains("No such file"));
  REQUIRE_THAT(error_of(d.path.string()), Catch::Contains("unknown mesh extension"));
}
