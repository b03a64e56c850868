// File helpers shared by every reader and writer: whole-file reads with clear errors, and atomic
// writes (temporary file in the same folder, fsync, rename) so a crash or a kill never leaves a
// half-written output behind.
#pragma once
#include <cstdint>
#include <stdexcept>
#include <string>
#include <vector>

namespace genudc {

// `s` with control characters (newline, tab, escape, DEL, ...) written as \xNN: text quoted from a
// file or a file name stays on one line and cannot drive the terminal.
std::string printable(const std::string& s);

// Errors about one file: what() is "<path>: <problem>", one line (printable()).
class FileError : public std::runtime_error {
 public:
  FileError(const std::string& path, const std::string& problem)
      : std::runtime_error(printable(path + ": " + problem)) {}
};

// Whole-file reads: regular files only (a device, FIFO or socket is an error, never a hang), at most
// max_input_file_bytes(); a broken symbolic link, a directory or a file that changes size while read
// is a FileError naming the path.
std::vector<uint8_t> read_file_bytes(const std::string& path);  // throws FileError
constexpr uint64_t kDefaultMaxInputBytes = uint64_t(8) << 30;    // 8 GiB
uint64_t max_input_file_bytes();  // GENUDC_MAX_INPUT_BYTES (bytes) or kDefaultMaxInputBytes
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
// For folder scans: throws FileError "<path>: broken symbolic link (its target does not exist)" when
// `path` is one: an input the user put there must not vanish silently from the scan.
void check_not_broken_symlink(const std::string& path);

}  // namespace genudc
