// safetensors files: 8-byte little-endian header length, JSON header, raw little-endian tensors.
// Used for .udc files (udc/udc_file.h) and checkpoints (nn/checkpoint.h); Python reads them with
// the `safetensors` package. The loader validates everything it can about the container: header
// length against the file size, JSON syntax, dtype names, shapes, offsets (in range, contiguous, no
// overlap, size = numel * dtype size). Value checks (ranges, NaN) belong to the caller.
#pragma once
#include <cstdint>
#include <map>
#include <string>
#include <vector>

namespace genudc {

enum class DType { F32, F64, U8, I32, I64, U64 };
const char* dtype_name(DType t);  // "F32", ...
size_t dtype_size(DType t);

struct StTensor {
  DType dtype = DType::F32;
  std::vector<int64_t> shape;
  std::vector<uint8_t> bytes;  // numel * dtype_size(dtype) bytes, little-endian
  int64_t numel() const;
  const float* f32() const { return reinterpret_cast<const float*>(bytes.data()); }
  const uint8_t* u8() const { return bytes.data(); }
};

class SafeTensors {
 public:
  std::map<std::string, std::string> metadata;  // "__metadata__": string -> string

  void add(const std::string& name, DType dtype, const std::vector<int64_t>& shape, const void* data);
  bool has(const std::string& name) const { return tensors_.count(name) != 0; }
  // The tensor `name`; throws "<source>: missing tensor 'name'" or a dtype/shape mismatch naming both.
  // An empty `shape` accepts any shape.
  const StTensor& get(const std::string& name, DType dtype, const std::vector<int64_t>& shape = {}) const;
  const std::map<std::string, StTensor>& tensors() const { return tensors_; }
  const std::string& meta(const std::string& key) const;  // throws when missing
  std::string source;  // file name, for error messages

 private:
  std::map<std::string, StTensor> tensors_;
};

// Atomic write (temporary file + rename). Throws FileError, also for a NaN/inf in a float tensor
// (no output holds one).
void save_safetensors(const std::string& path, const SafeTensors& st);
// The file's bytes, without the value check (tests craft hostile files with it).
std::vector<uint8_t> safetensors_bytes(const SafeTensors& st);
// Throws FileError "<path>: <problem>" for any malformed or truncated file.
SafeTensors load_safetensors(const std::string& path);
SafeTensors parse_safetensors(const std::vector<uint8_t>& bytes, const std::string& source);

}  // namespace genudc
