#include "fileio.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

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
  char suffix[32];
  std::snprintf(suffix, sizeof suffix, ".tmp%d.%08llx", int(getpid()),
                static_cast<unsigned long long>(gen() & 0xffffffffULL));
  // Keep the extension last: libraries that pick a format from the extension still see it.
  const size_t slash = path.find_last_of('/');
  const size_t dot = path.find_last_of('.');
  if (dot != std::string::npos && (slash == std::string::npos || dot > slash))
    return path.substr(0, dot) + suffix + path.substr(dot);
  return path + suffix;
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
