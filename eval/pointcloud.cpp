#include "pointcloud.h"

#include <omp.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <stdexcept>

#include "tensor/distributed.h"
#include "tensor/fileio.h"
#include "tensor/progress.h"

namespace genudc {

namespace {

bool ends_with(const std::string& s, const std::string& suffix) {
  if (s.size() < suffix.size()) return false;
  for (size_t i = 0; i < suffix.size(); ++i)
    if (std::tolower(static_cast<unsigned char>(s[s.size() - suffix.size() + i])) != suffix[i]) return false;
  return true;
}

// The value of `key` in a .npy header dict, up to the next top-level ',' or '}' (shape keeps its parens).
std::string npy_field(const std::string& header, const std::string& key, const std::string& path) {
  const size_t k = header.find("'" + key + "'");
  if (k == std::string::npos) throw FileError(path, "npy header has no '" + key + "'");
  size_t p = header.find(':', k);
  if (p == std::string::npos) throw FileError(path, "npy header is malformed");
  ++p;
  while (p < header.size() && header[p] == ' ') ++p;
  size_t e = p;
  if (e < header.size() && header[e] == '(') {
    e = header.find(')', e);
    if (e == std::string::npos) throw FileError(path, "npy header is malformed");
    ++e;
  } else {
    while (e < header.size() && header[e] != ',' && header[e] != '}') ++e;
  }
  return header.substr(p, e - p);
}

// The float the metrics compute with: finite, and within kMaxPointCoordinate so that squared distances
// and their sums stay finite in float (a double such as 1e39 is finite, its float is not). `where` names
// the place ("point 3: ", "line 7: ") and is only built for an error (it is called per coordinate).
template <class Where>
float checked_coordinate(double v, const std::string& path, const Where& where) {
  const float f = float(v);
  if (!std::isfinite(f)) throw FileError(path, where() + "non-finite value (as float32, the type the metrics use)");
  if (std::fabs(f) > kMaxPointCoordinate) {
    char buf[32];
    std::snprintf(buf, sizeof buf, "%.6g", v);
    throw FileError(path, where() + "coordinate " + buf + " exceeds 1e12 in magnitude");
  }
  return f;
}

PointCloud parse_npy(const std::vector<uint8_t>& bytes, const std::string& path) {
  if (bytes.size() < 10 || std::memcmp(bytes.data(), "\x93NUMPY", 6) != 0) throw FileError(path, "not a .npy file (bad magic)");
  const int major = bytes[6];
  size_t header_len, header_at;
  if (major == 1) {
    header_len = bytes[8] | (size_t(bytes[9]) << 8);
    header_at = 10;
  } else if (major == 2 || major == 3) {
    if (bytes.size() < 12) throw FileError(path, "truncated .npy header");
    header_len = bytes[8] | (size_t(bytes[9]) << 8) | (size_t(bytes[10]) << 16) | (size_t(bytes[11]) << 24);
    header_at = 12;
  } else {
    throw FileError(path, "unsupported .npy version " + std::to_string(major));
  }
  if (header_at + header_len > bytes.size()) throw FileError(path, "truncated .npy header");
  const std::string header(reinterpret_cast<const char*>(bytes.data() + header_at), header_len);
  const std::string descr = npy_field(header, "descr", path);
  const std::string fortran = npy_field(header, "fortran_order", path);
  const std::string shape = npy_field(header, "shape", path);
  size_t item;
  if (descr == "'<f4'") item = 4;
  else if (descr == "'<f8'") item = 8;
  else throw FileError(path, "dtype " + descr + " is not float32/float64 little-endian ('<f4'/'<f8')");
  if (fortran != "False") throw FileError(path, "fortran_order arrays are not supported");
  // shape "(N, 3)"
  long long n = -1, c = -1;
  char tail = 0;
  if (std::sscanf(shape.c_str(), "(%lld, %lld%c", &n, &c, &tail) != 3 || tail != ')' || n < 1 || c != 3)
    throw FileError(path, "shape " + shape + " is not (N, 3) with N >= 1");
  const size_t data_at = header_at + header_len;
  if (uint64_t(n) > (bytes.size() - data_at) / (3 * item))  // before multiplying: a header can claim 2^62 points
    throw FileError(path, "truncated: shape " + shape + " needs more data than the file's " +
                              std::to_string(bytes.size() - data_at) + " bytes");
  const size_t need = size_t(n) * 3 * item;
  if (bytes.size() - data_at < need)
    throw FileError(path, "truncated: " + std::to_string(bytes.size() - data_at) + " data bytes, shape needs " + std::to_string(need));
  if (bytes.size() - data_at > need) throw FileError(path, "trailing bytes after the array data");
  PointCloud pc(static_cast<size_t>(n));
  const uint8_t* d = bytes.data() + data_at;
  for (size_t i = 0; i < size_t(n) * 3; ++i) {
    double v;
    if (item == 4) {
      float f;
      std::memcpy(&f, d + 4 * i, 4);
      v = f;
    } else {
      std::memcpy(&v, d + 8 * i, 8);
    }
    pc[i / 3][i % 3] = checked_coordinate(v, path, [&] { return "point " + std::to_string(i / 3) + ": "; });
  }
  return pc;
}

PointCloud parse_xyz(const std::vector<uint8_t>& bytes, const std::string& path) {
  const std::string text(bytes.begin(), bytes.end());
  PointCloud pc;
  size_t line_no = 0, at = 0;
  while (at < text.size()) {
    size_t end = text.find('\n', at);
    if (end == std::string::npos) end = text.size();
    std::string line = text.substr(at, end - at);
    at = end + 1;
    ++line_no;
    const size_t hash = line.find('#');
    if (hash != std::string::npos) line.resize(hash);
    if (line.find_first_not_of(" \t\r,") == std::string::npos) continue;
    for (char& ch : line)
      if (ch == ',') ch = ' ';
    const char* s = line.c_str();
    Vec3f p;
    for (int k = 0; k < 3; ++k) {
      char* next = nullptr;
      const double v = std::strtod(s, &next);
      if (next == s) throw FileError(path, "line " + std::to_string(line_no) + ": expected 3 numbers");
      p[k] = checked_coordinate(v, path, [&] { return "line " + std::to_string(line_no) + ": "; });
      s = next;
    }
    pc.push_back(p);
  }
  if (pc.empty()) throw FileError(path, "no points");
  return pc;
}

}  // namespace

bool is_point_cloud_path(const std::string& path) { return ends_with(path, ".npy") || ends_with(path, ".xyz"); }

PointCloud read_point_cloud(const std::string& path) {
  const bool npy = ends_with(path, ".npy");
  if (!npy && !ends_with(path, ".xyz")) throw FileError(path, "not a point cloud (expected .npy or .xyz)");
  return parse_point_cloud(read_file_bytes(path), npy, path);
}

PointCloud parse_point_cloud(const std::vector<uint8_t>& bytes, bool npy, const std::string& source) {
  return npy ? parse_npy(bytes, source) : parse_xyz(bytes, source);
}

void check_cloud(const PointCloud& pc, const char* what) {
  for (size_t i = 0; i < pc.size(); ++i)
    for (int k = 0; k < 3; ++k)
      if (!(std::fabs(pc[i][k]) <= kMaxPointCoordinate))
        throw std::invalid_argument(std::string(what) + ": point " + std::to_string(i) +
                                    " has a coordinate that is NaN, infinite or beyond 1e12");
}

Normalization parse_normalization(const std::string& name) {
  if (name == "none") return Normalization::none;
  if (name == "bbox") return Normalization::bbox;
  if (name == "max_extent") return Normalization::max_extent;
  if (name == "unit_sphere") return Normalization::unit_sphere;
  if (name == "paper") return Normalization::paper;
  throw std::invalid_argument("unknown normalisation '" + name + "' (none, bbox, max_extent, unit_sphere, paper)");
}

const char* normalization_name(Normalization n) {
  switch (n) {
    case Normalization::none: return "none";
    case Normalization::bbox: return "bbox";
    case Normalization::max_extent: return "max_extent";
    case Normalization::unit_sphere: return "unit_sphere";
    case Normalization::paper: return "paper";
  }
  return "?";
}

void normalize_cloud(PointCloud& pc, Normalization n, bool from_mesh) {
  if (n == Normalization::none || pc.empty()) return;
  double lo[3], hi[3];
  for (int k = 0; k < 3; ++k) lo[k] = hi[k] = pc[0][k];
  for (const Vec3f& p : pc)
    for (int k = 0; k < 3; ++k) {
      lo[k] = std::min(lo[k], double(p[k]));
      hi[k] = std::max(hi[k], double(p[k]));
    }
  const double c[3] = {(lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2, (lo[2] + hi[2]) / 2};
  const double extent = std::max({hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2]});
  double target;  // the size the measure below is scaled to
  double measure = extent;
  switch (n) {
    case Normalization::bbox: target = 2; break;
    case Normalization::max_extent: target = 1; break;
    case Normalization::paper: target = from_mesh ? 1 : 2; break;
    default: {  // unit_sphere
      target = 1;
      measure = 0;
      for (const Vec3f& p : pc)
        measure = std::max(measure, std::sqrt((p[0] - c[0]) * (p[0] - c[0]) + (p[1] - c[1]) * (p[1] - c[1]) +
                                              (p[2] - c[2]) * (p[2] - c[2])));
    }
  }
  const double s = measure > 0 ? target / measure : 1.0;
  for (Vec3f& p : pc)
    for (int k = 0; k < 3; ++k) p[k] = float((p[k] - c[k]) * s);
}

std::vector<double> pairwise_matrix(int na, int nb, bool symmetric, const std::function<double(int, int)>& distance,
                                    Progress* progress) {
  if (symmetric && na != nb) throw std::invalid_argument("pairwise_matrix: symmetric needs a square matrix");
  std::vector<std::pair<int, int>> pairs;
  for (int i = 0; i < na; ++i)
    for (int j = symmetric ? i + 1 : 0; j < nb; ++j) pairs.push_back({i, j});
  // Under MPI each rank computes a contiguous share of the pairs; the values are gathered in pair order.
  const dist::Range mine = dist::my_share(int64_t(pairs.size()));
  std::vector<double> values(size_t(mine.size()));
  dist::agree([&] {
    std::string error;
#pragma omp parallel for schedule(static)
    for (long long p = 0; p < (long long)mine.size(); ++p) {
      const auto [i, j] = pairs[size_t(mine.first + p)];
      try {
        values[size_t(p)] = distance(i, j);
      } catch (const std::exception& e) {
#pragma omp critical(genudc_pairwise_error)
        if (error.empty()) error = e.what();
      }
      if (progress) progress->tick();
    }
    if (!error.empty()) throw std::runtime_error(error);
  });
  values = dist::all_gather(values);
  std::vector<double> d(size_t(na) * nb, 0.0);
  for (size_t p = 0; p < pairs.size(); ++p) {
    const auto [i, j] = pairs[p];
    d[size_t(i) * nb + j] = values[p];
    if (symmetric) d[size_t(j) * nb + i] = values[p];
  }
  return d;
}

}  // namespace genudc
