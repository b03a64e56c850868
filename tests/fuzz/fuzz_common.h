// Shared by the libFuzzer targets (tests/fuzz, `make fuzz`, docs/robustness.md): the loaders must
// either return or throw std::exception for any bytes — a crash, a sanitizer report, a hang
// (-timeout) or an allocation beyond -malloc_limit_mb is a bug.
#pragma once
#include <unistd.h>

#include <cstdint>
#include <cstdio>
#include <string>
#include <vector>

namespace genudc_fuzz {

// A file holding `data` (some loaders take only a path), unique per process, in $TMPDIR or /tmp.
inline std::string write_input(const uint8_t* data, size_t size, const char* ext) {
  const char* dir = std::getenv("TMPDIR");
  const std::string path = std::string(dir && *dir ? dir : "/tmp") + "/genudc-fuzz-" + std::to_string(getpid()) + ext;
  FILE* f = std::fopen(path.c_str(), "wb");
  if (!f) std::abort();
  if (size && std::fwrite(data, 1, size, f) != size) std::abort();
  std::fclose(f);
  return path;
}

}  // namespace genudc_fuzz
