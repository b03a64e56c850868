#include "png.h"

#include <zlib.h>

#include <algorithm>
#include <array>
#include <cctype>
#include <cstdlib>
#include <cstring>
#include <stdexcept>

#include "tensor/fileio.h"

namespace genudc {

namespace {

const uint8_t kSignature[8] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1A, '\n'};
const uint8_t kColorType[5] = {0, 0, 4, 2, 6};  // by channels: gray, gray+alpha, RGB, RGBA

uint32_t chunk_crc(const uint8_t* type_and_data, size_t n) {
  return uint32_t(::crc32(::crc32(0L, Z_NULL, 0), type_and_data, uInt(n)));
}

void put_u32be(std::vector<uint8_t>& out, uint32_t v) {
  for (int s = 24; s >= 0; s -= 8) out.push_back(uint8_t(v >> s));
}
uint32_t get_u32be(const uint8_t* p) {
  return (uint32_t(p[0]) << 24) | (uint32_t(p[1]) << 16) | (uint32_t(p[2]) << 8) | p[3];
}

// Appends one chunk: length, type, data, CRC over type + data.
void put_chunk(std::vector<uint8_t>& out, const char type[4], const std::vector<uint8_t>& data) {
  put_u32be(out, uint32_t(data.size()));
  const size_t type_at = out.size();
  out.insert(out.end(), type, type + 4);
  out.insert(out.end(), data.begin(), data.end());
  put_u32be(out, chunk_crc(out.data() + type_at, 4 + data.size()));
}

// The PNG filters' predictor of a byte from its left (a), upper (b) and upper-left (c) neighbours;
// filter 0..4 = none, sub, up, average, Paeth. Encoding stores x - predict, decoding adds it back.
uint8_t predict(int filter, int a, int b, int c) {
  switch (filter) {
    case 1: return uint8_t(a);
    case 2: return uint8_t(b);
    case 3: return uint8_t((a + b) / 2);
    case 4: {
      const int p = a + b - c, pa = std::abs(p - a), pb = std::abs(p - b), pc = std::abs(p - c);
      return uint8_t(pa <= pb && pa <= pc ? a : (pb <= pc ? b : c));
    }
    default: return 0;
  }
}

// Scanlines each prefixed by the filter byte, the filter chosen per row by the smallest sum of
// |residual| (residuals read as signed bytes). `bpp`: bytes per pixel, the distance of `a` and `c`.
std::vector<uint8_t> filter_rows(const uint8_t* px, int width, int height, int bpp) {
  const size_t row = size_t(width) * bpp;
  std::vector<uint8_t> out((row + 1) * size_t(height));
  std::vector<uint8_t> zeros(row, 0), trial(row);
  for (int y = 0; y < height; ++y) {
    const uint8_t* cur = px + size_t(y) * row;
    const uint8_t* up = y > 0 ? cur - row : zeros.data();
    uint8_t* dst = &out[size_t(y) * (row + 1)];
    uint64_t best_cost = UINT64_MAX;
    for (int f = 0; f <= 4; ++f) {
      uint64_t cost = 0;
      for (size_t i = 0; i < row; ++i) {
        const int a = i >= size_t(bpp) ? cur[i - bpp] : 0, c = i >= size_t(bpp) ? up[i - bpp] : 0;
        trial[i] = uint8_t(cur[i] - predict(f, a, up[i], c));
        cost += trial[i] < 128 ? trial[i] : 256 - trial[i];
      }
      if (cost < best_cost) {
        best_cost = cost;
        dst[0] = uint8_t(f);
        std::memcpy(dst + 1, trial.data(), row);
      }
    }
  }
  return out;
}

// Inverse of filter_rows: the filtered scanlines `raw` back to the pixels `px`.
void unfilter_rows(const std::vector<uint8_t>& raw, int width, int height, int bpp, uint8_t* px,
                   const std::string& source) {
  const size_t row = size_t(width) * bpp;
  const std::vector<uint8_t> zeros(row, 0);
  for (int y = 0; y < height; ++y) {
    const uint8_t* src = &raw[size_t(y) * (row + 1)];
    if (src[0] > 4) throw FileError(source, "row " + std::to_string(y) + " has the unknown filter type " + std::to_string(src[0]));
    uint8_t* cur = px + size_t(y) * row;
    const uint8_t* up = y > 0 ? cur - row : zeros.data();
    for (size_t i = 0; i < row; ++i) {
      const int a = i >= size_t(bpp) ? cur[i - bpp] : 0, c = i >= size_t(bpp) ? up[i - bpp] : 0;
      cur[i] = uint8_t(src[1 + i] + predict(src[0], a, up[i], c));
    }
  }
}

// Inflates a zlib stream that must hold exactly `size` bytes (the Adler-32 is checked by zlib).
std::vector<uint8_t> inflate_exact(const std::vector<uint8_t>& z, size_t size, const std::string& source) {
  std::vector<uint8_t> out(size);
  z_stream s{};
  if (inflateInit(&s) != Z_OK) throw std::runtime_error("png: zlib inflateInit failed");
  s.next_in = const_cast<Bytef*>(z.data());
  s.avail_in = uInt(z.size());
  s.next_out = out.data();
  s.avail_out = uInt(size);
  const int rc = inflate(&s, Z_FINISH);
  const size_t got = size - s.avail_out;
  inflateEnd(&s);
  if (rc == Z_STREAM_END && got == size) return out;
  if (rc == Z_STREAM_END || (rc == Z_BUF_ERROR && s.avail_in == 0))
    throw FileError(source, "image data holds " + std::to_string(got) + " bytes, the header needs " + std::to_string(size));
  if (rc == Z_BUF_ERROR) throw FileError(source, "image data holds more bytes than the header needs");
  throw FileError(source, "corrupt image data (zlib: " + std::string(s.msg ? s.msg : "error") + ")");
}

}  // namespace

std::vector<uint8_t> encode_png(int width, int height, int channels, const uint8_t* pixels) {
  if (width <= 0 || height <= 0 || width > (1 << 20) || height > (1 << 20))
    throw std::invalid_argument("png: bad image size " + std::to_string(width) + "x" + std::to_string(height));
  if (channels < 1 || channels > 4) throw std::invalid_argument("png: channels must be 1..4");
  const std::vector<uint8_t> raw = filter_rows(pixels, width, height, channels);
  std::vector<uint8_t> z(compressBound(uLong(raw.size())));
  uLongf zlen = uLongf(z.size());
  if (compress2(z.data(), &zlen, raw.data(), uLong(raw.size()), Z_BEST_COMPRESSION) != Z_OK)
    throw std::runtime_error("png: zlib compress2 failed");
  z.resize(zlen);

  std::vector<uint8_t> png(kSignature, kSignature + 8);
  std::vector<uint8_t> ihdr;
  put_u32be(ihdr, uint32_t(width));
  put_u32be(ihdr, uint32_t(height));
  ihdr.insert(ihdr.end(), {8, kColorType[channels], 0, 0, 0});  // depth 8, deflate, filter 0, no interlace
  put_chunk(png, "IHDR", ihdr);
  put_chunk(png, "IDAT", z);
  put_chunk(png, "IEND", {});
  return png;
}

PngImage decode_png(const std::vector<uint8_t>& bytes, const std::string& source) {
  if (bytes.size() < 8 || std::memcmp(bytes.data(), kSignature, 8) != 0) throw FileError(source, "not a PNG file (no PNG signature)");
  PngImage img;
  std::vector<uint8_t> z;
  bool end = false;
  for (size_t at = 8; !end;) {
    if (bytes.size() - at < 12) throw FileError(source, "truncated PNG: no IEND chunk");
    const uint32_t len = get_u32be(&bytes[at]);
    if (len > bytes.size() - at - 12) throw FileError(source, "truncated PNG: a chunk runs past the end of the file");
    const std::string type(reinterpret_cast<const char*>(&bytes[at + 4]), 4);
    if (get_u32be(&bytes[at + 8 + len]) != chunk_crc(&bytes[at + 4], len + 4))
      throw FileError(source, "chunk " + type + " fails its CRC check");
    const uint8_t* d = &bytes[at + 8];
    if ((type == "IHDR") != (at == 8)) throw FileError(source, "IHDR must be the first chunk");
    if (type == "IHDR") {
      if (len != 13) throw FileError(source, "IHDR chunk of " + std::to_string(len) + " bytes (13 expected)");
      const uint32_t w = get_u32be(d), h = get_u32be(d + 4);
      const uint8_t* ct = std::find(kColorType + 1, kColorType + 5, d[9]);
      if (d[8] != 8 || ct == kColorType + 5 || d[10] != 0 || d[11] != 0 || d[12] != 0)
        throw FileError(source, "only 8-bit gray, gray+alpha, RGB and RGBA without interlacing are read");
      if (w == 0 || h == 0 || uint64_t(w) * h > (uint64_t(1) << 28))
        throw FileError(source, "image size " + std::to_string(w) + "x" + std::to_string(h) + " outside 1..2^28 pixels");
      img.width = int(w);
      img.height = int(h);
      img.channels = int(ct - kColorType);
    } else if (type == "IDAT") {
      z.insert(z.end(), d, d + len);
    } else if (type == "IEND") {
      end = true;
    } else if (std::isupper(static_cast<unsigned char>(type[0]))) {
      throw FileError(source, "unsupported critical chunk " + type);
    }
    at += 12 + size_t(len);
  }
  const size_t row = size_t(img.width) * img.channels;
  const std::vector<uint8_t> raw = inflate_exact(z, (row + 1) * size_t(img.height), source);
  img.pixels.resize(row * size_t(img.height));
  unfilter_rows(raw, img.width, img.height, img.channels, img.pixels.data(), source);
  return img;
}

PngImage read_png(const std::string& path) { return decode_png(read_file_bytes(path), path); }

void check_png_path(const std::string& path) {
  const size_t slash = path.find_last_of('/'), dot = path.find_last_of('.');
  std::string ext = dot == std::string::npos || (slash != std::string::npos && dot < slash) ? "" : path.substr(dot);
  for (char& c : ext) c = char(std::tolower(static_cast<unsigned char>(c)));
  if (ext != ".png")
    throw FileError(path, ext.empty() ? "the output needs the .png extension (only PNG is written)"
                                      : "cannot write " + ext + ": only PNG is written; name the output .png");
}

void write_png(const std::string& path, int width, int height, int channels, const uint8_t* pixels) {
  check_png_path(path);
  const std::vector<uint8_t> bytes = encode_png(width, height, channels, pixels);
  write_file_atomic(path, bytes.data(), bytes.size());
}

}  // namespace genudc
