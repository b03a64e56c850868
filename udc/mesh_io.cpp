#include "mesh_io.h"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstring>
#include <unordered_map>

#include "mesh_text.h"
#include "tensor/fileio.h"

namespace genudc {

using namespace mesh_detail;

namespace {

// ---------------------------------------------------------------------------------------------
// OBJ: "v x y z [w | r g b]", "f a b c ..." with "i", "i/t", "i//n", "i/t/n", negative = relative.

TriMesh parse_obj(const char* b, const char* e, const std::string& src) {
  TriMesh m;
  m.source = src;
  LineReader lr(b, e);
  std::vector<std::pair<const char*, const char*>> tok;
  std::vector<int64_t> poly;
  int64_t max_index = -1, max_index_line = 0;  // positive indices may point forward: checked at the end
  const char *lb, *le;
  while (lr.next(lb, le)) {
    tokenize(lb, le, tok);
    if (tok.empty()) continue;
    const std::string key(tok[0].first, tok[0].second);
    if (key == "v") {
      if (tok.size() < 4) throw FileError(src, at_line(lr.line_no) + "vertex with fewer than 3 coordinates");
      Vec3d p;
      for (int c = 0; c < 3; ++c) {
        if (!parse_double(tok[1 + c].first, tok[1 + c].second, p[c]))
          throw FileError(src, at_line(lr.line_no) + "bad vertex coordinate '" + token_str(tok[1 + c]) + "'");
        check_coordinate(p[c], src, "line", lr.line_no);
      }
      m.vertices.push_back(p);
    } else if (key == "f") {
      // Faces of 1 or 2 vertices (real files have some) are lines without area: indices are still
      // checked, but they add no triangle.
      if (tok.size() < 2) throw FileError(src, at_line(lr.line_no) + "face without vertices");
      poly.clear();
      for (size_t t = 1; t < tok.size(); ++t) {
        const char* slash = std::find(tok[t].first, tok[t].second, '/');
        int64_t idx;
        if (!parse_int64(tok[t].first, slash, idx) || idx == 0)
          throw FileError(src, at_line(lr.line_no) + "bad face index '" + token_str(tok[t]) + "'");
        const int64_t nv = int64_t(m.vertices.size());
        const int64_t zero_based = idx > 0 ? idx - 1 : nv + idx;
        if (zero_based < 0 || (idx < 0 && zero_based >= nv))
          throw FileError(src, at_line(lr.line_no) + "face index " + std::to_string(idx) + " out of range (" +
                                   std::to_string(nv) + " vertices so far)");
        if (zero_based > INT32_MAX) throw FileError(src, at_line(lr.line_no) + "face index too large");
        if (zero_based > max_index) {
          max_index = zero_based;
          max_index_line = lr.line_no;
        }
        poly.push_back(zero_based);
      }
      add_polygon(m, poly);
    }
    // vt, vn, g, o, s, usemtl, mtllib, l, p: not geometry we need.
  }
  if (max_index >= int64_t(m.vertices.size()))
    throw FileError(src, at_line(max_index_line) + "face index " + std::to_string(max_index + 1) + " out of range (" +
                             std::to_string(m.vertices.size()) + " vertices)");
  return m;
}

// ---------------------------------------------------------------------------------------------
// OFF: [C|N|ST...]OFF header, "nv nf ne", nv vertex lines (first 3 numbers), nf face lines
// "n i1 .. in [colour]". Line-based, so trailing colours on face lines are ignored.

TriMesh parse_off(const char* b, const char* e, const std::string& src) {
  TriMesh m;
  m.source = src;
  LineReader lr(b, e);
  std::vector<std::pair<const char*, const char*>> tok;
  const char *lb, *le;
  auto next_tokens = [&]() {  // next line with tokens; false at EOF
    while (lr.next(lb, le)) {
      tokenize(lb, le, tok);
      if (!tok.empty()) return true;
    }
    return false;
  };
  if (!next_tokens()) throw FileError(src, "empty OFF file");
  const std::string head(tok[0].first, tok[0].second);
  if (head.size() < 3 || head.compare(head.size() - 3, 3, "OFF") != 0)
    throw FileError(src, "not an OFF file (first word '" + token_str(tok[0]) + "')");
  if (head.find("4") != std::string::npos || head.find('n') != std::string::npos)
    throw FileError(src, "unsupported OFF variant '" + head + "' (only 3D OFF/COFF/NOFF/STOFF)");
  if (tok.size() >= 2 && std::string(tok[1].first, tok[1].second) == "BINARY")
    throw FileError(src, "binary OFF is not supported");
  std::vector<std::pair<const char*, const char*>> counts(tok.begin() + 1, tok.end());
  if (counts.empty()) {
    if (!next_tokens()) throw FileError(src, "truncated OFF file: no vertex/face counts");
    counts = tok;
  }
  int64_t nv, nf;
  if (counts.size() < 2 || !parse_int64(counts[0].first, counts[0].second, nv) ||
      !parse_int64(counts[1].first, counts[1].second, nf) || nv < 0 || nf < 0)
    throw FileError(src, at_line(lr.line_no) + "bad OFF counts line");
  if (nv > INT32_MAX || nf > INT32_MAX) throw FileError(src, "OFF counts too large");
  // A vertex line takes at least 6 bytes ("0 0 0\n"), a face line 4 ("1 0\n"): counts beyond half the
  // file size cannot be real, and are refused before allocating (a truncated file says so below).
  if (nv > (e - b) / 2 || nf > (e - b) / 2)
    throw FileError(src, "OFF header counts (" + std::to_string(nv) + " vertices, " + std::to_string(nf) +
                             " faces) exceed what the file's " + std::to_string(e - b) + " bytes can hold");
  m.vertices.resize(size_t(nv));
  for (int64_t i = 0; i < nv; ++i) {
    if (!next_tokens())
      throw FileError(src, "truncated OFF file: header says " + std::to_string(nv) + " vertices, found " +
                               std::to_string(i));
    if (tok.size() < 3) throw FileError(src, at_line(lr.line_no) + "vertex with fewer than 3 coordinates");
    for (int c = 0; c < 3; ++c) {
      if (!parse_double(tok[c].first, tok[c].second, m.vertices[size_t(i)][c]))
        throw FileError(src, at_line(lr.line_no) + "bad vertex coordinate '" + token_str(tok[c]) + "'");
      check_coordinate(m.vertices[size_t(i)][c], src, "line", lr.line_no);
    }
  }
  std::vector<int64_t> poly;
  for (int64_t f = 0; f < nf; ++f) {
    if (!next_tokens())
      throw FileError(src, "truncated OFF file: header says " + std::to_string(nf) + " faces, found " +
                               std::to_string(f));
    int64_t n;
    if (!parse_int64(tok[0].first, tok[0].second, n) || n < 1 || int64_t(tok.size()) < n + 1)
      throw FileError(src, at_line(lr.line_no) + "bad face line (needs a count >= 1 and that many indices)");
    poly.clear();
    for (int64_t t = 1; t <= n; ++t) {
      int64_t idx;
      if (!parse_int64(tok[size_t(t)].first, tok[size_t(t)].second, idx))
        throw FileError(src, at_line(lr.line_no) + "bad face index '" + token_str(tok[size_t(t)]) + "'");
      if (idx < 0 || idx >= nv)
        throw FileError(src, at_line(lr.line_no) + "face index " + std::to_string(idx) + " out of range (" +
                                 std::to_string(nv) + " vertices)");
      poly.push_back(idx);
    }
    add_polygon(m, poly);
  }
  if (next_tokens())
    throw FileError(src, at_line(lr.line_no) + "data after the " + std::to_string(nf) +
                             " faces the header declares (wrong counts?)");
  return m;
}

// ---------------------------------------------------------------------------------------------
// STL. Binary: 80-byte header, uint32 count, count x 50 bytes. ASCII: "solid", "vertex x y z" x 3
// per facet. A file that starts with "solid" but whose size matches the binary layout is binary
// (many exporters write "solid" into the binary header).

struct PosHash {
  size_t operator()(const Vec3d& p) const {
    uint64_t h = 1469598103934665603ULL;
    for (double v : p) {
      uint64_t bits;
      std::memcpy(&bits, &v, 8);
      if (v == 0) bits = 0;  // +0 and -0 weld
      h = (h ^ bits) * 1099511628211ULL;
    }
    return size_t(h ^ (h >> 29));
  }
};

// Welds corners by exact position and appends the triangle.
struct Welder {
  TriMesh& m;
  std::unordered_map<Vec3d, int32_t, PosHash> ids;
  explicit Welder(TriMesh& mesh) : m(mesh) {}
  int32_t id(const Vec3d& p) {
    auto it = ids.emplace(p, int32_t(m.vertices.size()));
    if (it.second) m.vertices.push_back(p);
    return it.first->second;
  }
};

TriMesh parse_stl_binary(const uint8_t* b, size_t size, const std::string& src) {
  TriMesh m;
  m.source = src;
  if (size < 84) throw FileError(src, "truncated binary STL: " + std::to_string(size) + " bytes, header needs 84");
  uint32_t n;
  std::memcpy(&n, b + 80, 4);
  const uint64_t need = 84 + 50ULL * n;
  if (size < need)
    throw FileError(src, "truncated binary STL: header says " + std::to_string(n) + " triangles (" +
                             std::to_string(need) + " bytes), file has " + std::to_string(size) + " bytes");
  Welder w(m);
  m.faces.reserve(n);
  w.ids.reserve(size_t(n) * 2);
  for (uint32_t t = 0; t < n; ++t) {
    const uint8_t* rec = b + 84 + 50ULL * t + 12;  // skip the normal
    Tri tri;
    for (int c = 0; c < 3; ++c) {
      float xyz[3];
      std::memcpy(xyz, rec + 12 * c, 12);
      Vec3d p{xyz[0], xyz[1], xyz[2]};
      for (double v : p) check_coordinate(v, src, "triangle", t);
      tri[c] = w.id(p);
    }
    m.faces.push_back(tri);
  }
  return m;
}

TriMesh parse_stl_ascii(const char* b, const char* e, const std::string& src) {
  TriMesh m;
  m.source = src;
  Welder w(m);
  LineReader lr(b, e);
  std::vector<std::pair<const char*, const char*>> tok;
  const char *lb, *le;
  Tri tri{};
  int corner = 0;
  int64_t facets_open = 0;
  while (lr.next(lb, le)) {
    tokenize(lb, le, tok);
    if (tok.empty()) continue;
    const std::string key(tok[0].first, tok[0].second);
    if (key == "facet") {
      if (corner != 0) throw FileError(src, at_line(lr.line_no) + "facet with fewer than 3 vertices");
      ++facets_open;
    } else if (key == "vertex") {
      if (tok.size() < 4) throw FileError(src, at_line(lr.line_no) + "vertex with fewer than 3 coordinates");
      if (corner == 3) throw FileError(src, at_line(lr.line_no) + "facet with more than 3 vertices");
      Vec3d p;
      for (int c = 0; c < 3; ++c) {
        if (!parse_double(tok[1 + c].first, tok[1 + c].second, p[c]))
          throw FileError(src, at_line(lr.line_no) + "bad vertex coordinate '" + token_str(tok[1 + c]) + "'");
        check_coordinate(p[c], src, "line", lr.line_no);
      }
      tri[corner++] = w.id(p);
    } else if (key == "endfacet") {
      if (corner != 3) throw FileError(src, at_line(lr.line_no) + "facet without exactly 3 vertices");
      m.faces.push_back(tri);
      corner = 0;
      --facets_open;
    }
  }
  if (corner != 0 || facets_open != 0) throw FileError(src, "truncated ASCII STL: last facet is incomplete");
  return m;
}

TriMesh parse_stl(const std::vector<uint8_t>& bytes, const std::string& src) {
  const size_t size = bytes.size();
  bool binary = true;
  if (size >= 5 && std::memcmp(bytes.data(), "solid", 5) == 0) {
    binary = false;
    if (size >= 84) {  // binary file with "solid" in its header?
      uint32_t n;
      std::memcpy(&n, bytes.data() + 80, 4);
      if (84 + 50ULL * n == size) binary = true;
    }
  }
  if (binary) return parse_stl_binary(bytes.data(), size, src);
  const char* b = reinterpret_cast<const char*>(bytes.data());
  return parse_stl_ascii(b, b + size, src);
}

// ---------------------------------------------------------------------------------------------
// Writers

void append_double(std::string& s, double v) {
  char buf[32];
  auto r = std::to_chars(buf, buf + sizeof buf, v);
  s.append(buf, r.ptr);
}

void append_int(std::string& s, int64_t v) {
  char buf[24];
  auto r = std::to_chars(buf, buf + sizeof buf, v);
  s.append(buf, r.ptr);
}

}  // namespace

std::string file_extension(const std::string& path) {
  const size_t slash = path.find_last_of('/');
  const size_t dot = path.find_last_of('.');
  if (dot == std::string::npos || (slash != std::string::npos && dot < slash)) return "";
  std::string ext = path.substr(dot + 1);
  for (char& c : ext) c = char(std::tolower(static_cast<unsigned char>(c)));
  return ext;
}

bool is_mesh_file(const std::string& path) {
  const std::string ext = file_extension(path);
  return ext == "obj" || ext == "off" || ext == "ply" || ext == "stl";
}

void validate_mesh(const TriMesh& m) {
  const std::string& src = m.source.empty() ? std::string("<mesh>") : m.source;
  if (m.faces.empty()) throw FileError(src, m.vertices.empty() ? "no vertices and no faces" : "no faces");
  for (size_t i = 0; i < m.vertices.size(); ++i)
    for (double v : m.vertices[i]) check_coordinate(v, src, "vertex", int64_t(i));
  const int64_t nv = int64_t(m.vertices.size());
  for (size_t f = 0; f < m.faces.size(); ++f)
    for (int32_t idx : m.faces[f])
      if (idx < 0 || idx >= nv)
        throw FileError(src, "face " + std::to_string(f) + ": index " + std::to_string(idx) + " out of range (" +
                                 std::to_string(nv) + " vertices)");
}

TriMesh parse_mesh(const std::vector<uint8_t>& bytes, const std::string& format, const std::string& source) {
  if (bytes.empty()) throw FileError(source, "empty file");
  const char* b = reinterpret_cast<const char*>(bytes.data());
  const char* e = b + bytes.size();
  TriMesh m;
  if (format == "obj") {
    m = parse_obj(b, e, source);
  } else if (format == "off") {
    m = parse_off(b, e, source);
  } else if (format == "stl") {
    m = parse_stl(bytes, source);
  } else if (format == "ply") {
    m = parse_ply(bytes, source);
  } else {
    throw FileError(source, "unknown mesh format '" + format + "' (expected obj, off, ply or stl)");
  }
  validate_mesh(m);
  return m;
}

TriMesh read_mesh(const std::string& path) {
  const std::string ext = file_extension(path);
  if (!is_mesh_file(path)) throw FileError(path, "unknown mesh extension '" + ext + "' (expected .obj .off .ply .stl)");
  return parse_mesh(read_file_bytes(path), ext, path);
}

std::string mesh_to_obj(const TriMesh& m) {
  std::string s;
  s.reserve(m.vertices.size() * 40 + m.faces.size() * 24);
  for (const Vec3d& p : m.vertices) {
    s += "v ";
    append_double(s, p[0]);
    s += ' ';
    append_double(s, p[1]);
    s += ' ';
    append_double(s, p[2]);
    s += '\n';
  }
  for (const Tri& t : m.faces) {
    s += "f ";
    append_int(s, int64_t(t[0]) + 1);
    s += ' ';
    append_int(s, int64_t(t[1]) + 1);
    s += ' ';
    append_int(s, int64_t(t[2]) + 1);
    s += '\n';
  }
  return s;
}

std::vector<uint8_t> mesh_to_ply(const TriMesh& m) {
  std::string head = "ply\nformat binary_little_endian 1.0\ncomment genudc\nelement vertex ";
  append_int(head, int64_t(m.vertices.size()));
  head += "\nproperty double x\nproperty double y\nproperty double z\nelement face ";
  append_int(head, int64_t(m.faces.size()));
  head += "\nproperty list uchar int vertex_indices\nend_header\n";
  std::vector<uint8_t> out(head.begin(), head.end());
  const size_t off = out.size();
  out.resize(off + m.vertices.size() * 24 + m.faces.size() * 13);
  uint8_t* p = out.data() + off;
  for (const Vec3d& v : m.vertices) {
    std::memcpy(p, v.data(), 24);  // x86-64: little endian
    p += 24;
  }
  for (const Tri& t : m.faces) {
    *p++ = 3;
    std::memcpy(p, t.data(), 12);
    p += 12;
  }
  return out;
}

void write_mesh(const std::string& path, const TriMesh& mesh) {
  const std::string ext = file_extension(path);
  for (size_t i = 0; i < mesh.vertices.size(); ++i)  // no output holds NaN/inf
    for (double v : mesh.vertices[i])
      if (!std::isfinite(v))
        throw FileError(path, "refusing to write: vertex " + std::to_string(i) + " has a NaN or infinite coordinate");
  if (ext == "obj") {
    write_file_atomic(path, mesh_to_obj(mesh));
  } else if (ext == "ply") {
    const std::vector<uint8_t> b = mesh_to_ply(mesh);
    write_file_atomic(path, b.data(), b.size());
  } else {
    throw FileError(path, "cannot write mesh format '" + ext + "' (use .obj or .ply)");
  }
}

}  // namespace genudc
