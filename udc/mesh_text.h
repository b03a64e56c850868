// Internal to the mesh readers (mesh_io.cpp, mesh_io_ply.cpp): text scanning shared by the formats.
#pragma once
#include <charconv>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <string>
#include <utility>
#include <vector>

#include "mesh.h"
#include "mesh_io.h"
#include "tensor/fileio.h"

namespace genudc::mesh_detail {

// ---------------------------------------------------------------------------------------------
// Text scanning

inline bool is_space(char c) { return c == ' ' || c == '\t' || c == '\r' || c == '\f' || c == '\v'; }

// One line of a text file split into whitespace-separated tokens.
struct LineReader {
  const char* p;
  const char* end;
  int64_t line_no = 0;
  LineReader(const char* b, const char* e) : p(b), end(e) {}
  // The next line (without '\n'); false at end of file.
  bool next(const char*& lb, const char*& le) {
    if (p >= end) return false;
    lb = p;
    const void* nl = std::memchr(p, '\n', size_t(end - p));
    le = nl ? static_cast<const char*>(nl) : end;
    p = nl ? le + 1 : end;
    ++line_no;
    return true;
  }
};

// Splits [b, e) into tokens, stopping at '#' (comment).
inline void tokenize(const char* b, const char* e, std::vector<std::pair<const char*, const char*>>& out) {
  out.clear();
  while (b < e) {
    while (b < e && is_space(*b)) ++b;
    if (b >= e || *b == '#') break;
    const char* s = b;
    while (b < e && !is_space(*b)) ++b;
    out.emplace_back(s, b);
  }
}

inline bool parse_double(const char* b, const char* e, double& v) {
  if (b < e && *b == '+') ++b;
  auto r = std::from_chars(b, e, v);
  return r.ec == std::errc() && r.ptr == e;
}

inline bool parse_int64(const char* b, const char* e, int64_t& v) {
  if (b < e && *b == '+') ++b;
  auto r = std::from_chars(b, e, v);
  return r.ec == std::errc() && r.ptr == e;
}

inline std::string at_line(int64_t line) { return "line " + std::to_string(line) + ": "; }

inline std::string token_str(const std::pair<const char*, const char*>& t) {
  std::string s(t.first, t.second);
  return s.size() > 40 ? s.substr(0, 40) + "..." : s;
}

// "1e+39", "-2.5": for messages (std::to_string would print 40 digits).
inline std::string short_number(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.6g", v);
  return buf;
}

// Checks one coordinate of the place "<what> <n>" ("line 7", "vertex 3", "triangle 0"), which prefixes
// the message; the text is only built for an error, as this runs for every coordinate read.
inline void check_coordinate(double v, const std::string& source, const char* what, int64_t n) {
  if (std::isfinite(v) && std::fabs(v) <= kMaxMeshCoordinate) return;
  const std::string where = std::string(what) + " " + std::to_string(n) + ": ";
  if (!std::isfinite(v)) throw FileError(source, where + "coordinate is NaN or infinite");
  throw FileError(source, where + "coordinate " + short_number(v) + " exceeds 1e15 in magnitude");
}

// Appends the fan triangulation of polygon `poly` (already 0-based, checked later).
inline void add_polygon(TriMesh& m, const std::vector<int64_t>& poly) {
  for (size_t i = 1; i + 1 < poly.size(); ++i)
    m.faces.push_back({int32_t(poly[0]), int32_t(poly[i]), int32_t(poly[i + 1])});
}


// PLY (mesh_io_ply.cpp): ascii, binary_little_endian or binary_big_endian.
TriMesh parse_ply(const std::vector<uint8_t>& bytes, const std::string& src);

}  // namespace genudc::mesh_detail
