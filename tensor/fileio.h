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

// Writes `bytes` to `path` atomically. Throws FileError. The temporary beside `path` is named
// ".NAME.tmp-PID-XXXXXXXX" (NAME = the file name with its extension): hidden, and with an extension
// no reader takes as input, so a leftover of a killed process never looks like an input file.
void write_file_atomic(const std::string& path, const void* bytes, size_t size);
inline void write_file_atomic(const std::string& path, const std::string& text) {
  write_file_atomic(path, text.data(), text.size());
}

// True if the file name (no folder) is a temporary of write_file_atomic: the current pattern above or
// the older "NAME.tmpPID.XXXXXXXX.EXT", which kept the real extension.
bool is_temporary_file_name(const std::string& filename);
// For folder scans: true if `path` is a stale temporary of write_file_atomic, after one line on
// stderr ("warning: PATH: skipping a stale temporary file of an interrupted write"). Skip it then.
bool skip_stale_temporary(const std::string& path);

}  // namespace genudc
