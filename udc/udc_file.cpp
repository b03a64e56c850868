#include "udc_file.h"

#include <charconv>
#include <cmath>
#include <sstream>

#include "fit.h"
#include "mesh_io.h"
#include "tensor/fileio.h"

namespace genudc {

namespace {

std::string fmt17(double v) {
  char buf[32];
  auto r = std::to_chars(buf, buf + sizeof buf, v);  // shortest round-trip form
  return std::string(buf, r.ptr);
}

double parse_meta_double(const SafeTensors& st, const std::string& key, const std::string& text) {
  double v;
  const char* b = text.data();
  const char* e = b + text.size();
  auto r = std::from_chars(b, e, v);
  if (r.ec != std::errc() || r.ptr != e || !std::isfinite(v))
    throw FileError(st.source, "metadata '" + key + "' is not a finite number: '" + text + "'");
  return v;
}

}  // namespace

bool is_udc(const SafeTensors& st) { return st.metadata.count(kUdcFormatKey) != 0; }

SafeTensors udc_to_safetensors(const UdcGrid& g) {
  SafeTensors st;
  const std::vector<int64_t> shape{3, g.X, g.X, g.X};
  st.add("F", DType::U8, shape, g.F.data());
  st.add("V", DType::F32, shape, g.V.data());
  st.metadata[kUdcFormatKey] = kUdcFormatVersion;
  st.metadata["resolution"] = std::to_string(g.X);
  st.metadata["transform_scale"] = fmt17(g.transform.scale);
  st.metadata["transform_offset"] =
      fmt17(g.transform.offset[0]) + " " + fmt17(g.transform.offset[1]) + " " + fmt17(g.transform.offset[2]);
  st.metadata["source"] = g.source;
  return st;
}

void save_udc(const std::string& path, const UdcGrid& grid) {
  const UdcTransform& t = grid.transform;
  if (!std::isnormal(t.scale) || !std::isfinite(t.offset[0]) || !std::isfinite(t.offset[1]) || !std::isfinite(t.offset[2]))
    throw FileError(path, "refusing to write: the grid transform is not finite (scale " + fmt17(t.scale) + ")");
  save_safetensors(path, udc_to_safetensors(grid));
}

UdcGrid udc_from_safetensors(const SafeTensors& st) {
  const std::string& src = st.source;
  if (!is_udc(st)) throw FileError(src, "not a .udc file (no '" + std::string(kUdcFormatKey) + "' metadata)");
  if (st.meta(kUdcFormatKey) != kUdcFormatVersion)
    throw FileError(src, "unsupported .udc format version '" + st.meta(kUdcFormatKey) + "' (expected " +
                             kUdcFormatVersion + ")");
  const std::string& res = st.meta("resolution");
  int X = 0;
  auto r = std::from_chars(res.data(), res.data() + res.size(), X);
  if (r.ec != std::errc() || r.ptr != res.data() + res.size() || X < 2 || X > kFitMaxResolution)
    throw FileError(src, "bad resolution '" + res + "' (expected 2..512)");
  UdcGrid g;
  g.X = X;
  const std::vector<int64_t> shape{3, X, X, X};
  const StTensor& F = st.get("F", DType::U8, shape);
  const StTensor& V = st.get("V", DType::F32, shape);
  g.F.assign(F.u8(), F.u8() + F.numel());
  g.V.assign(V.f32(), V.f32() + V.numel());
  g.transform.scale = parse_meta_double(st, "transform_scale", st.meta("transform_scale"));
  if (!(g.transform.scale > 0)) throw FileError(src, "metadata 'transform_scale' must be positive");
  {
    std::istringstream in(st.meta("transform_offset"));
    std::string parts[3], extra;
    if (!(in >> parts[0] >> parts[1] >> parts[2]) || (in >> extra))
      throw FileError(src, "metadata 'transform_offset' must hold 3 numbers");
    for (int a = 0; a < 3; ++a) g.transform.offset[a] = parse_meta_double(st, "transform_offset", parts[a]);
  }
  // Extraction maps grid points p in [0, X]^3 back by (p - offset) / scale: a denormal or tiny scale,
  // or a huge offset, would give infinite or absurd mesh coordinates. Same bound as the mesh readers.
  if (!std::isnormal(g.transform.scale))
    throw FileError(src, "metadata 'transform_scale' is denormal: '" + st.meta("transform_scale") + "'");
  for (int a = 0; a < 3; ++a)
    if (!((X + std::fabs(g.transform.offset[a])) / g.transform.scale <= kMaxMeshCoordinate))
      throw FileError(src, "metadata 'transform_scale' / 'transform_offset' map the grid beyond 1e15 mesh units");
  g.source = st.metadata.count("source") ? st.meta("source") : "";
  for (int c = 0; c < 3; ++c)
    for (int i = 0; i < X; ++i)
      for (int j = 0; j < X; ++j)
        for (int k = 0; k < X; ++k) {
          const uint8_t f = g.F[g.at(c, i, j, k)];
          if (f > 1)
            throw FileError(src, "F[" + std::to_string(c) + "," + std::to_string(i) + "," + std::to_string(j) + "," +
                                     std::to_string(k) + "] = " + std::to_string(f) + " is not 0 or 1");
          if (f && !g.inner_edge(c, i, j, k))
            throw FileError(src, "F[" + std::to_string(c) + "," + std::to_string(i) + "," + std::to_string(j) + "," +
                                     std::to_string(k) + "] flags a non-inner (padding) edge");
        }
  for (size_t e = 0; e < g.V.size(); ++e) {
    const float v = g.V[e];
    if (!(v >= 0.0f && v <= 1.0f))
      throw FileError(src, "V element " + std::to_string(e) + " = " + std::to_string(v) +
                               (std::isfinite(v) ? " is outside [0, 1]" : " is not finite"));
  }
  return g;
}

UdcGrid load_udc(const std::string& path) { return udc_from_safetensors(load_safetensors(path)); }

}  // namespace genudc
