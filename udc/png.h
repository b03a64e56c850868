// PNG writer and reader (8-bit gray / gray+alpha / RGB / RGBA, not interlaced), compressed with zlib.
// The writer picks a filter per row (the one with the smallest sum of |residual|, libpng's heuristic)
// and deflates at the best compression level: renders and plots come out 5-10x smaller than the raw
// pixels. Same pixels -> same bytes (zlib's deflate is deterministic for one version and level).
#pragma once
#include <cstdint>
#include <string>
#include <vector>

namespace genudc {

// The PNG file bytes of a w x h image; pixels: (h, w, channels) row-major, channels in {1, 2, 3, 4}.
std::vector<uint8_t> encode_png(int width, int height, int channels, const uint8_t* pixels);

// encode_png + atomic write (temp file + rename). Throws FileError / std::invalid_argument; refuses a
// path not ending in .png (check_png_path): PNG bytes never go under another format's name.
void write_png(const std::string& path, int width, int height, int channels, const uint8_t* pixels);
// Throws FileError "<path>: ..." unless the file name ends in .png (any case); for commands to check
// their -o before doing the work.
void check_png_path(const std::string& path);

struct PngImage {
  int width = 0, height = 0, channels = 0;
  std::vector<uint8_t> pixels;  // (height, width, channels)
};
// Decodes what encode_png writes and what other encoders write in the same formats: every chunk CRC,
// the zlib stream (with its Adler-32) and the filter bytes are checked; ancillary chunks are skipped.
// Palette, 16-bit and interlaced images are refused. Throws FileError naming `source`.
PngImage decode_png(const std::vector<uint8_t>& bytes, const std::string& source);
PngImage read_png(const std::string& path);

}  // namespace genudc
