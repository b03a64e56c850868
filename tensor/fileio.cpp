#include "fileio.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cctype>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <random>

namespace genudc {

std::vector<uint8_t> read_file_bytes(const std::string& path) {
  struct stat st;
  if (stat(path.c_str(), &st) != 0) throw FileError(path, std::strerror(errno));
  if (S_ISDIR(st.st_mode)) throw FileError(path, "is a directory");
  FILE* f = std::fopen(path.c_str(), "rb");
  if (!f) throw FileError(path, std::strerror(errno));
  std::vector<uint8_t> data;
  uint8_t buf[1 << 16];
  size_t n;
  while ((n = std::fread(buf, 1, sizeof buf, f)) > 0) data.insert(data.end(), buf, buf + n);
  const bool err = std::ferror(f);
  std::fclose(f);
  if (err) throw FileError(path, "read error");
  return data;
}

std::string read_file_text(const std::string& path) {
  const std::vector<uint8_t> b = read_file_bytes(path);
  return std::string(b.begin(), b.end());
}

static std::string temp_name_for(const std::string& path) {
  static thread_local std::mt19937_64 gen{std::random_device{}()};
  char suffix[48];
  std::snprintf(suffix, sizeof suffix, ".tmp-%d-%08llx", int(getpid()),
                static_cast<unsigned long long>(gen() & 0xffffffffULL));
  // ".NAME.tmp-PID-XXXXXXXX": hidden, and its extension is no input format's (see fileio.h).
  const size_t slash = path.find_last_of('/');
  const size_t start = slash == std::string::npos ? 0 : slash + 1;
  return path.substr(0, start) + "." + path.substr(start) + suffix;
}

// "tmp" + digits + "." + 8 hex digits starting at `s[i]`; returns the position after it, or npos.
static size_t match_tmp_pid_hex(const std::string& s, size_t i, char after_tmp, char after_pid) {
  if (s.compare(i, 3, "tmp") != 0) return std::string::npos;
  i += 3;
  if (after_tmp && (i >= s.size() || s[i++] != after_tmp)) return std::string::npos;
  const size_t d0 = i;
  while (i < s.size() && s[i] >= '0' && s[i] <= '9') ++i;
  if (i == d0 || i >= s.size() || s[i++] != after_pid) return std::string::npos;
  for (int k = 0; k < 8; ++k, ++i)
    if (i >= s.size() || !std::isxdigit(static_cast<unsigned char>(s[i])) || std::isupper(static_cast<unsigned char>(s[i])))
      return std::string::npos;
  return i;
}

bool is_temporary_file_name(const std::string& name) {
  for (size_t dot = name.find('.'); dot != std::string::npos; dot = name.find('.', dot + 1)) {
    // current: ".NAME.tmp-PID-XXXXXXXX"
    if (name[0] == '.' && dot > 1 && match_tmp_pid_hex(name, dot + 1, '-', '-') == name.size()) return true;
    // older: "NAME.tmpPID.XXXXXXXX" then nothing or ".EXT" (no further dot)
    const size_t end = dot > 0 ? match_tmp_pid_hex(name, dot + 1, 0, '.') : std::string::npos;
    if (end == name.size() || (end != std::string::npos && name[end] == '.' && name.find('.', end + 1) == std::string::npos))
      return true;
  }
  return false;
}

bool skip_stale_temporary(const std::string& path) {
  const size_t slash = path.find_last_of('/');
  if (!is_temporary_file_name(slash == std::string::npos ? path : path.substr(slash + 1))) return false;
  std::fprintf(stderr, "warning: %s: skipping a stale temporary file of an interrupted write\n", path.c_str());
  return true;
}

static void commit_temp(const std::string& tmp, const std::string& path) {
  int fd = ::open(tmp.c_str(), O_RDONLY);
  if (fd >= 0) {
    ::fsync(fd);
    ::close(fd);
  }
  if (std::rename(tmp.c_str(), path.c_str()) != 0) {
    const std::string why = std::strerror(errno);
    std::remove(tmp.c_str());
    throw FileError(path, "cannot rename temporary file: " + why);
  }
}

void write_file_atomic(const std::string& path, const void* bytes, size_t size) {
  const std::string tmp = temp_name_for(path);
  FILE* f = std::fopen(tmp.c_str(), "wb");
  if (!f) throw FileError(path, std::string("cannot write: ") + std::strerror(errno));
  const size_t w = size ? std::fwrite(bytes, 1, size, f) : 0;
  const bool ok = (w == size) && std::fflush(f) == 0;
  if (std::fclose(f) != 0 || !ok) {
    std::remove(tmp.c_str());
    throw FileError(path, "write failed (disk full?)");
  }
  commit_temp(tmp, path);
}

}  // namespace genudc
