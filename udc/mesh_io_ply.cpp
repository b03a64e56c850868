// PLY reader (mesh_io.h): header of elements and (list) properties, ascii or binary of either byte order.
#include <algorithm>
#include <cstring>

#include "mesh_text.h"

namespace genudc::mesh_detail {

namespace {

// ---------------------------------------------------------------------------------------------
// PLY: header of elements and (list) properties; ascii, binary_little_endian or binary_big_endian.
// Reads x, y, z of "vertex" and the first list property of "face"; other elements are skipped.

enum class PlyType { I8, U8, I16, U16, I32, U32, F32, F64 };

bool ply_type(const std::string& s, PlyType& t) {
  static const std::pair<const char*, PlyType> names[] = {
      {"char", PlyType::I8},     {"int8", PlyType::I8},     {"uchar", PlyType::U8},   {"uint8", PlyType::U8},
      {"short", PlyType::I16},   {"int16", PlyType::I16},   {"ushort", PlyType::U16}, {"uint16", PlyType::U16},
      {"int", PlyType::I32},     {"int32", PlyType::I32},   {"uint", PlyType::U32},   {"uint32", PlyType::U32},
      {"float", PlyType::F32},   {"float32", PlyType::F32}, {"double", PlyType::F64}, {"float64", PlyType::F64}};
  for (const auto& n : names)
    if (s == n.first) {
      t = n.second;
      return true;
    }
  return false;
}

size_t ply_size(PlyType t) {
  switch (t) {
    case PlyType::I8:
    case PlyType::U8: return 1;
    case PlyType::I16:
    case PlyType::U16: return 2;
    case PlyType::I32:
    case PlyType::U32:
    case PlyType::F32: return 4;
    case PlyType::F64: return 8;
  }
  return 0;
}

struct PlyProperty {
  std::string name;
  bool is_list = false;
  PlyType count_type = PlyType::U8, type = PlyType::F32;
};

struct PlyElement {
  std::string name;
  int64_t count = 0;
  std::vector<PlyProperty> props;
};

// Reads binary values of one PLY file with the file's byte order; throws on truncation.
struct PlyBinary {
  const uint8_t* p;
  const uint8_t* end;
  bool big_endian;
  const std::string& src;
  double read(PlyType t) {
    const size_t n = ply_size(t);
    if (size_t(end - p) < n) throw FileError(src, "truncated binary PLY data");
    uint8_t buf[8];
    std::memcpy(buf, p, n);
    if (big_endian)
      for (size_t i = 0; i < n / 2; ++i) std::swap(buf[i], buf[n - 1 - i]);
    p += n;
    switch (t) {
      case PlyType::I8: return double(int8_t(buf[0]));
      case PlyType::U8: return double(buf[0]);
      case PlyType::I16: { int16_t v; std::memcpy(&v, buf, 2); return v; }
      case PlyType::U16: { uint16_t v; std::memcpy(&v, buf, 2); return v; }
      case PlyType::I32: { int32_t v; std::memcpy(&v, buf, 4); return v; }
      case PlyType::U32: { uint32_t v; std::memcpy(&v, buf, 4); return v; }
      case PlyType::F32: { float v; std::memcpy(&v, buf, 4); return v; }
      case PlyType::F64: { double v; std::memcpy(&v, buf, 8); return v; }
    }
    return 0;
  }
};

// Reads ASCII values as a token stream.
struct PlyAscii {
  const char* p;
  const char* end;
  const std::string& src;
  double read(PlyType) {
    while (p < end && (is_space(*p) || *p == '\n')) ++p;
    if (p >= end) throw FileError(src, "truncated ASCII PLY data");
    const char* s = p;
    while (p < end && !is_space(*p) && *p != '\n') ++p;
    double v;
    if (!parse_double(s, p, v)) throw FileError(src, "bad number '" + std::string(s, std::min(p, s + 40)) + "' in PLY data");
    return v;
  }
};

// Each element needs at least this many bytes of body: its fixed-size values and list counts (binary),
// or one character and a separator per property (ASCII). Checked before anything is allocated.
void check_ply_counts(const std::vector<PlyElement>& elements, bool ascii, uint64_t body_bytes, const std::string& src) {
  for (const PlyElement& el : elements) {
    uint64_t min_bytes = 0;
    for (const PlyProperty& pr : el.props) min_bytes += ascii ? 2 : ply_size(pr.is_list ? pr.count_type : pr.type);
    // 4x slack: a slightly truncated file gets the precise "truncated" error while reading; an absurd
    // count (2^31 vertices in a small file) never reaches the allocation
    if (uint64_t(el.count) * std::max<uint64_t>(min_bytes, 1) > 4 * body_bytes + 64)
      throw FileError(src, "PLY header declares " + std::to_string(el.count) + " '" + el.name.substr(0, 40) +
                               "' elements, more than the file's " + std::to_string(body_bytes) + " data bytes can hold");
  }
}

template <class Reader>
void read_ply_body(Reader& rd, const std::vector<PlyElement>& elements, TriMesh& m, const std::string& src) {
  std::vector<int64_t> poly;
  for (const PlyElement& el : elements) {
    const bool is_vertex = el.name == "vertex", is_face = el.name == "face";
    int xyz[3] = {-1, -1, -1};
    int face_list = -1;
    for (size_t k = 0; k < el.props.size(); ++k) {
      const PlyProperty& pr = el.props[k];
      if (is_vertex && !pr.is_list && pr.name.size() == 1 && pr.name[0] >= 'x' && pr.name[0] <= 'z')
        xyz[pr.name[0] - 'x'] = int(k);
      if (is_face && pr.is_list && face_list < 0) face_list = int(k);
    }
    if (is_vertex && (xyz[0] < 0 || xyz[1] < 0 || xyz[2] < 0))
      throw FileError(src, "PLY vertex element lacks x, y or z");
    if (is_face && face_list < 0) throw FileError(src, "PLY face element has no vertex index list");
    if (is_vertex) m.vertices.resize(size_t(el.count));
    for (int64_t i = 0; i < el.count; ++i) {
      for (size_t k = 0; k < el.props.size(); ++k) {
        const PlyProperty& pr = el.props[k];
        if (!pr.is_list) {
          const double v = rd.read(pr.type);
          for (int c = 0; c < 3; ++c)
            if (is_vertex && xyz[c] == int(k)) {
              check_coordinate(v, src, "vertex", int64_t(i));
              m.vertices[size_t(i)][c] = v;
            }
          continue;
        }
        const double nd = rd.read(pr.count_type);
        if (!(nd >= 0) || nd > 1e6 || nd != std::floor(nd))
          throw FileError(src, el.name + " " + std::to_string(i) + ": bad list length");
        const int64_t n = int64_t(nd);
        const bool take = is_face && int(k) == face_list;
        if (take) {
          poly.clear();
        }
        for (int64_t t = 0; t < n; ++t) {
          const double idx = rd.read(pr.type);
          if (!take) continue;
          if (!(idx >= 0) || idx >= double(m.vertices.size()) || idx != std::floor(idx))
            throw FileError(src, "face " + std::to_string(i) + ": index " + std::to_string(idx) +
                                     " out of range (" + std::to_string(m.vertices.size()) + " vertices)");
          poly.push_back(int64_t(idx));
        }
        if (take) add_polygon(m, poly);
      }
    }
  }
}

}  // namespace

TriMesh parse_ply(const std::vector<uint8_t>& bytes, const std::string& src) {
  TriMesh m;
  m.source = src;
  const char* b = reinterpret_cast<const char*>(bytes.data());
  const char* e = b + bytes.size();
  LineReader lr(b, e);
  std::vector<std::pair<const char*, const char*>> tok;
  const char *lb, *le;
  if (!lr.next(lb, le) || std::string(lb, le).rfind("ply", 0) != 0) throw FileError(src, "not a PLY file (no 'ply' magic)");
  std::string format;
  std::vector<PlyElement> elements;
  bool header_done = false;
  while (lr.next(lb, le)) {
    tokenize(lb, le, tok);
    if (tok.empty()) continue;
    std::vector<std::string> w;
    for (auto& t : tok) w.emplace_back(t.first, t.second);
    if (w[0] == "end_header") {
      header_done = true;
      break;
    }
    if (w[0] == "format" && w.size() >= 2) {
      format = w[1];
    } else if (w[0] == "element" && w.size() >= 3) {
      PlyElement el;
      el.name = w[1];
      if (!parse_int64(tok[2].first, tok[2].second, el.count) || el.count < 0 || el.count > INT32_MAX)
        throw FileError(src, at_line(lr.line_no) + "bad element count");
      elements.push_back(el);
    } else if (w[0] == "property") {
      if (elements.empty()) throw FileError(src, at_line(lr.line_no) + "property before any element");
      PlyProperty pr;
      if (w.size() >= 5 && w[1] == "list") {
        pr.is_list = true;
        if (!ply_type(w[2], pr.count_type) || !ply_type(w[3], pr.type))
          throw FileError(src, at_line(lr.line_no) + "unknown PLY list type");
        pr.name = w[4];
      } else if (w.size() >= 3 && ply_type(w[1], pr.type)) {
        pr.name = w[2];
      } else {
        throw FileError(src, at_line(lr.line_no) + "bad PLY property line");
      }
      elements.back().props.push_back(pr);
    } else if (w[0] != "comment" && w[0] != "obj_info") {
      throw FileError(src, at_line(lr.line_no) + "unknown PLY header line '" + w[0] + "'");
    }
  }
  if (!header_done) throw FileError(src, "truncated PLY header (no end_header)");
  const uint8_t* body = reinterpret_cast<const uint8_t*>(lr.p);
  check_ply_counts(elements, format == "ascii", uint64_t(e - lr.p), src);
  // The vertex element must come before faces so indices can be checked.
  bool seen_vertex = false;
  for (const PlyElement& el : elements) {
    if (el.name == "vertex") seen_vertex = true;
    if (el.name == "face" && !seen_vertex) throw FileError(src, "PLY face element before vertex element");
  }
  const std::string extra = "data after the elements the header declares (wrong counts?)";
  if (format == "ascii") {
    PlyAscii rd{lr.p, e, src};
    read_ply_body(rd, elements, m, src);
    while (rd.p < e && (is_space(*rd.p) || *rd.p == '\n')) ++rd.p;
    if (rd.p != e) throw FileError(src, extra);
  } else if (format == "binary_little_endian" || format == "binary_big_endian") {
    PlyBinary rd{body, bytes.data() + bytes.size(), format == "binary_big_endian", src};
    read_ply_body(rd, elements, m, src);
    if (rd.p != rd.end) throw FileError(src, extra);
  } else {
    throw FileError(src, "unknown PLY format '" + format + "'");
  }
  return m;
}

}  // namespace genudc::mesh_detail
