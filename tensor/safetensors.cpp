#include "safetensors.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <nlohmann/json.hpp>

#include "fileio.h"
#include "json_reader.h"
#include "json_text.h"

namespace genudc {

using nlohmann::json;

const char* dtype_name(DType t) {
  switch (t) {
    case DType::F32: return "F32";
    case DType::F64: return "F64";
    case DType::U8: return "U8";
    case DType::I32: return "I32";
    case DType::I64: return "I64";
    case DType::U64: return "U64";
  }
  return "?";
}

size_t dtype_size(DType t) {
  switch (t) {
    case DType::U8: return 1;
    case DType::F32:
    case DType::I32: return 4;
    default: return 8;
  }
}

static bool dtype_from_name(const std::string& s, DType& out) {
  for (DType t : {DType::F32, DType::F64, DType::U8, DType::I32, DType::I64, DType::U64})
    if (s == dtype_name(t)) {
      out = t;
      return true;
    }
  return false;
}

static std::string shape_str(const std::vector<int64_t>& s) {
  std::string r = "(";
  for (size_t i = 0; i < s.size(); ++i) r += (i ? ", " : "") + std::to_string(s[i]);
  return r + ")";
}

int64_t StTensor::numel() const {
  int64_t n = 1;
  for (int64_t d : shape) n *= d;
  return n;
}

void SafeTensors::add(const std::string& name, DType dtype, const std::vector<int64_t>& shape, const void* data) {
  StTensor t;
  t.dtype = dtype;
  t.shape = shape;
  const size_t nbytes = size_t(t.numel()) * dtype_size(dtype);
  t.bytes.resize(nbytes);
  if (nbytes) std::memcpy(t.bytes.data(), data, nbytes);
  tensors_[name] = std::move(t);
}

const StTensor& SafeTensors::get(const std::string& name, DType dtype, const std::vector<int64_t>& shape) const {
  auto it = tensors_.find(name);
  if (it == tensors_.end()) throw FileError(source, "missing tensor '" + name + "'");
  const StTensor& t = it->second;
  if (t.dtype != dtype)
    throw FileError(source, "tensor '" + name + "' has dtype " + dtype_name(t.dtype) + ", expected " +
                                dtype_name(dtype));
  if (!shape.empty() && t.shape != shape)
    throw FileError(source, "tensor '" + name + "' has shape " + shape_str(t.shape) + ", expected " +
                                shape_str(shape));
  return t;
}

const std::string& SafeTensors::meta(const std::string& key) const {
  auto it = metadata.find(key);
  if (it == metadata.end()) throw FileError(source, "missing metadata '" + key + "'");
  return it->second;
}

// Index of the first NaN/inf element of a float tensor, or -1.
static int64_t first_non_finite(const StTensor& t) {
  const int64_t n = t.numel();
  for (int64_t i = 0; i < n; ++i) {
    double v;
    if (t.dtype == DType::F32) {
      float f;
      std::memcpy(&f, t.bytes.data() + 4 * i, 4);
      v = f;
    } else if (t.dtype == DType::F64) {
      std::memcpy(&v, t.bytes.data() + 8 * i, 8);
    } else {
      return -1;
    }
    if (!std::isfinite(v)) return i;
  }
  return -1;
}

std::vector<uint8_t> safetensors_bytes(const SafeTensors& st) {
  json header = json::object();
  if (!st.metadata.empty()) header["__metadata__"] = st.metadata;
  uint64_t offset = 0;
  for (const auto& [name, t] : st.tensors()) {
    header[name] = {{"dtype", dtype_name(t.dtype)}, {"shape", t.shape}, {"data_offsets", {offset, offset + t.bytes.size()}}};
    offset += t.bytes.size();
  }
  std::string h = json_text(header);
  while ((8 + h.size()) % 8) h += ' ';  // keep the data 8-byte aligned
  std::vector<uint8_t> out(8 + h.size() + offset);
  const uint64_t hlen = h.size();
  for (int i = 0; i < 8; ++i) out[i] = uint8_t(hlen >> (8 * i));
  std::memcpy(out.data() + 8, h.data(), h.size());
  size_t pos = 8 + h.size();
  for (const auto& [name, t] : st.tensors()) {
    if (!t.bytes.empty()) std::memcpy(out.data() + pos, t.bytes.data(), t.bytes.size());
    pos += t.bytes.size();
  }
  return out;
}

void save_safetensors(const std::string& path, const SafeTensors& st) {
  for (const auto& [name, t] : st.tensors())  // no output holds NaN/inf: refuse before writing anything
    if (const int64_t i = first_non_finite(t); i >= 0)
      throw FileError(path, "refusing to write: tensor '" + name + "' element " + std::to_string(i) + " is NaN or infinite");
  const std::vector<uint8_t> out = safetensors_bytes(st);
  write_file_atomic(path, out.data(), out.size());
}

SafeTensors parse_safetensors(const std::vector<uint8_t>& bytes, const std::string& source) {
  auto fail = [&](const std::string& why) -> FileError { return FileError(source, why); };
  if (bytes.size() < 8) throw fail("not a safetensors file (" + std::to_string(bytes.size()) + " bytes, truncated)");
  uint64_t hlen = 0;
  for (int i = 0; i < 8; ++i) hlen |= uint64_t(bytes[i]) << (8 * i);
  if (hlen > bytes.size() - 8)
    throw fail("header length " + std::to_string(hlen) + " exceeds the file size (truncated or not safetensors)");
  json header;
  try {
    header = parse_json_bounded(bytes.begin() + 8, bytes.begin() + 8 + long(hlen));
  } catch (const std::exception& e) {
    throw fail(std::string("malformed JSON header: ") + e.what());
  }
  if (!header.is_object()) throw fail("header is not a JSON object");
  const uint64_t data_size = bytes.size() - 8 - hlen;
  const uint8_t* data = bytes.data() + 8 + hlen;

  SafeTensors st;
  st.source = source;
  std::vector<std::pair<uint64_t, uint64_t>> ranges;
  for (auto it = header.begin(); it != header.end(); ++it) {
    const std::string& name = it.key();
    const json& v = it.value();
    if (name == "__metadata__") {
      if (!v.is_object()) throw fail("__metadata__ is not an object");
      for (auto m = v.begin(); m != v.end(); ++m) {
        if (!m.value().is_string()) throw fail("metadata '" + m.key() + "' is not a string");
        st.metadata[m.key()] = m.value().get<std::string>();
      }
      continue;
    }
    try {
      DType dt;
      if (!dtype_from_name(v.at("dtype").get<std::string>(), dt))
        throw fail("tensor '" + name + "' has unsupported dtype " + v.at("dtype").dump());
      std::vector<int64_t> shape = StrictJsonReader::integers<int64_t>(v.at("shape"), "shape");
      std::vector<uint64_t> off = StrictJsonReader::integers<uint64_t>(v.at("data_offsets"), "data_offsets");
      if (off.size() != 2 || off[0] > off[1] || off[1] > data_size)
        throw fail("tensor '" + name + "' has data offsets outside the file (truncated?)");
      if (shape.size() > 8) throw fail("tensor '" + name + "' has " + std::to_string(shape.size()) + " dimensions (at most 8)");
      int64_t numel = 1;
      for (int64_t d : shape) {
        if (d < 0) throw fail("tensor '" + name + "' has a negative extent");
        if (__builtin_mul_overflow(numel, d, &numel))  // a product beyond int64 is a corrupt header
          throw fail("tensor '" + name + "' of shape " + shape_str(shape) + " is larger than the file");
      }
      if (uint64_t(numel) > data_size)  // before numel * dtype_size, which could wrap
        throw fail("tensor '" + name + "' of shape " + shape_str(shape) + " is larger than the file");
      if (uint64_t(numel) * dtype_size(dt) != off[1] - off[0])
        throw fail("tensor '" + name + "' of shape " + shape_str(shape) + " needs " +
                   std::to_string(uint64_t(numel) * dtype_size(dt)) + " bytes, has " +
                   std::to_string(off[1] - off[0]));
      st.add(name, dt, shape, data + off[0]);
      ranges.push_back({off[0], off[1]});
    } catch (const FileError&) {
      throw;
    } catch (const std::exception& e) {
      throw fail("tensor '" + name + "' has a malformed entry: " + e.what());
    }
  }
  std::sort(ranges.begin(), ranges.end());
  uint64_t expect = 0;
  for (const auto& [b, e] : ranges) {
    if (b != expect) throw fail("tensor data overlaps or leaves gaps (corrupt header)");
    expect = e;
  }
  if (expect != data_size)
    throw fail("file has " + std::to_string(data_size - expect) + " bytes after the last tensor");
  return st;
}

SafeTensors load_safetensors(const std::string& path) { return parse_safetensors(read_file_bytes(path), path); }

}  // namespace genudc
