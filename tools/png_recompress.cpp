// png_recompress FILE.png...: rewrites each PNG through genudc's writer (udc/png.h: per-row filters,
// zlib at the best level) when that makes it smaller, after checking that the new bytes decode to
// exactly the same pixels. For the pictures under docs/img, which genudc once wrote as stored
// (uncompressed) deflate blocks:  build/png_recompress docs/img/*.png
// Not installed; a maintenance tool. Exit code 1 if any file could not be read or rewritten.
#include <cstdio>
#include <exception>
#include <string>
#include <vector>

#include "tensor/fileio.h"
#include "udc/png.h"

int main(int argc, char** argv) {
  using namespace genudc;
  if (argc < 2) {
    std::fprintf(stderr, "usage: png_recompress FILE.png...\n");
    return 1;
  }
  int failed = 0;
  for (int i = 1; i < argc; ++i) {
    const std::string path = argv[i];
    try {
      const std::vector<uint8_t> old_bytes = read_file_bytes(path);
      const PngImage img = decode_png(old_bytes, path);
      const std::vector<uint8_t> new_bytes = encode_png(img.width, img.height, img.channels, img.pixels.data());
      if (decode_png(new_bytes, path).pixels != img.pixels) throw FileError(path, "re-encoded pixels differ (not written)");
      const bool smaller = new_bytes.size() < old_bytes.size();
      if (smaller) write_file_atomic(path, new_bytes.data(), new_bytes.size());
      std::printf("%s: %dx%d, %zu -> %zu bytes (%s)\n", path.c_str(), img.width, img.height, old_bytes.size(),
                  new_bytes.size(), smaller ? "rewritten" : "kept, not smaller");
    } catch (const std::exception& e) {
      std::fprintf(stderr, "%s\n", e.what());
      ++failed;
    }
  }
  return failed ? 1 : 0;
}
