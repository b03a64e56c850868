// PNG writer (8-bit gray / gray+alpha / RGB / RGBA), uncompressed: zlib "stored" deflate blocks with
// the Adler-32 and CRC-32 checks the format requires. Previews and plots are small, so size is fine.
#pragma once
#include <cstdint>
#include <string>
#include <vector>

namespace genudc {

uint32_t crc32(const uint8_t* data, size_t n, uint32_t crc = 0);   // PNG/zlib CRC-32 (IEEE, reflected)
uint32_t adler32(const uint8_t* data, size_t n, uint32_t adler = 1);

// The PNG file bytes of a w x h image; pixels: (h, w, channels) row-major, channels in {1, 2, 3, 4}.
std::vector<uint8_t> encode_png(int width, int height, int channels, const uint8_t* pixels);

// encode_png + atomic write (temp file + rename). Throws FileError / std::invalid_argument; refuses a
// path not ending in .png (check_png_path): PNG bytes never go under another format's name.
void write_png(const std::string& path, int width, int height, int channels, const uint8_t* pixels);
// Throws FileError "<path>: ..." unless the file name ends in .png (any case); for commands to check
// their -o before doing the work.
void check_png_path(const std::string& path);

}  // namespace genudc
