// File helpers shared by every reader and writer: whole-file reads with clear errors, and atomic
// writes (temporary file in the same folder, fsync, rename) so a crash or a kill never leaves a
// half-written output behind.
#pragma once
#include <cstdint>
#include <stdexcept>
#include <string>
#include <vector>

namespace genudc {

// Errors about one file: what() is "<path>: <problem>".
class FileError : public std::runtime_error {
 public:
  FileError(const std::string& path, const std::string& problem)
      : std::runtime_error(path + ": " + problem) {}
};

std::vector<uint8_t> read_file_bytes(const std::string& path);  // throws FileError
std::string read_file_text(const std::string& path);             // throws FileError

// Writes `bytes` to `path` atomically. Throws FileError.
void write_file_atomic(const std::string& path, const void* bytes, size_t size);
inline void write_file_atomic(const std::string& path, const std::string& text) {
  write_file_atomic(path, text.data(), text.size());
}

}  // namespace genudc
