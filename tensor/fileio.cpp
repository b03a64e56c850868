#include "fileio.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cctype>
#include <cerrno>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <random>

namespace genudc {

std::string printable(const std::string& s) {
  std::string out;
  out.reserve(s.size());
  for (const char ch : s) {
    const unsigned char c = static_cast<unsigned char>(ch);
    if (c >= 0x20 && c != 0x7f) {
      out += ch;
    } else {
      char buf[8];
      std::snprintf(buf, sizeof buf, "\\x%02x", c);
      out += buf;
    }
  }
  return out;
}

uint64_t max_input_file_bytes() {
  static const uint64_t limit = [] {
    const char* env = std::getenv("GENUDC_MAX_INPUT_BYTES");
    char* end = nullptr;
    const unsigned long long v = env ? std::strtoull(env, &end, 10) : 0;
    return env && end != env && *end == '\0' && v > 0 ? uint64_t(v) : kDefaultMaxInputBytes;
  }();
  return limit;
}

std::vector<uint8_t> read_file_bytes(const std::string& path) {
  // O_NONBLOCK: opening a FIFO must not wait for a writer; fstat of the opened file (not stat of the
  // name) is the one that counts, so a swap between the check and the read changes nothing.
  const int fd = ::open(path.c_str(), O_RDONLY | O_NONBLOCK | O_CLOEXEC);
  if (fd < 0) {
    const int err = errno;
    if (err == ENOENT) check_not_broken_symlink(path);
    throw FileError(path, std::strerror(err));
  }
  struct Closer {
    int fd;
    ~Closer() { ::close(fd); }
  } closer{fd};
  struct stat st;
  if (::fstat(fd, &st) != 0) throw FileError(path, std::strerror(errno));
  if (S_ISDIR(st.st_mode)) throw FileError(path, "is a directory");
  if (!S_ISREG(st.st_mode)) throw FileError(path, "not a regular file (a device, FIFO or socket cannot be read as input)");
  const uint64_t limit = max_input_file_bytes();
  if (uint64_t(st.st_size) > limit)
    throw FileError(path, "file is " + std::to_string(st.st_size) + " bytes, more than the limit of " +
                              std::to_string(limit) + " (GENUDC_MAX_INPUT_BYTES)");
  std::vector<uint8_t> data;
  try {
    data.resize(size_t(st.st_size));
  } catch (const std::bad_alloc&) {
    throw FileError(path, "out of memory reading " + std::to_string(st.st_size) + " bytes");
  }
  size_t got = 0;
  while (got < data.size()) {
    const ssize_t n = ::read(fd, data.data() + got, data.size() - got);
    if (n < 0 && errno == EINTR) continue;
    if (n < 0) throw FileError(path, std::string("read error: ") + std::strerror(errno));
    if (n == 0) throw FileError(path, "file shrank while being read");
    got += size_t(n);
  }
  uint8_t probe;
  ssize_t more;
  while ((more = ::read(fd, &probe, 1)) < 0 && errno == EINTR) {
  }
  if (more > 0) throw FileError(path, "file grew while being read (is another process writing it?)");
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
  std::fprintf(stderr, "warning: %s: skipping a stale temporary file of an interrupted write\n", printable(path).c_str());
  return true;
}

void check_not_broken_symlink(const std::string& path) {
  struct stat st;
  if (::lstat(path.c_str(), &st) == 0 && S_ISLNK(st.st_mode) && ::stat(path.c_str(), &st) != 0)
    throw FileError(path, "broken symbolic link (its target does not exist)");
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
  int err = ok ? 0 : errno;
  if (std::fclose(f) != 0 && ok) err = errno;
  if (!ok || err) {
    std::remove(tmp.c_str());
    throw FileError(path, std::string("write failed, nothing written: ") +
                              (err == EFBIG ? "file too large (file-size limit, ulimit -f)" : std::strerror(err)));
  }
  commit_temp(tmp, path);
}

}  // namespace genudc
