// PNG writer and reader (udc/png.h): the bytes are checked by an independent reading of the format
// (bitwise CRC-32, zlib's own inflate, the spec's unfiltering written out here), renders compress,
// and damaged or unsupported files are refused with the file named.
#include <catch2/catch.hpp>
#include <zlib.h>

#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>

#include "tensor/fileio.h"
#include "tensor/rng.h"
#include "udc/mesh_io.h"
#include "udc/png.h"
#include "udc/render.h"
#include "udc_test_util.h"

using namespace genudc;

namespace {

uint32_t be32(const uint8_t* p) { return (uint32_t(p[0]) << 24) | (uint32_t(p[1]) << 16) | (uint32_t(p[2]) << 8) | p[3]; }

// Bitwise CRC-32 written independently of zlib's table-driven one.
uint32_t crc_bitwise(const uint8_t* d, size_t n) {
  uint32_t c = 0xFFFFFFFFu;
  for (size_t i = 0; i < n; ++i) {
    c ^= d[i];
    for (int k = 0; k < 8; ++k) c = (c >> 1) ^ (0xEDB88320u & (0u - (c & 1u)));
  }
  return ~c;
}

struct Chunk {
  std::string type;
  size_t at;  // offset of the data in the file
  uint32_t len;
};

// The chunks of a PNG, each CRC checked with crc_bitwise; the file must end with IEND.
std::vector<Chunk> chunks_checked(const std::vector<uint8_t>& png) {
  REQUIRE(png.size() > 8);
  REQUIRE(std::memcmp(png.data(), "\x89PNG\r\n\x1a\n", 8) == 0);
  std::vector<Chunk> out;
  size_t at = 8;
  while (out.empty() || out.back().type != "IEND") {
    REQUIRE(at + 12 <= png.size());
    const uint32_t len = be32(&png[at]);
    REQUIRE(at + 12 + len <= png.size());
    REQUIRE(be32(&png[at + 8 + len]) == crc_bitwise(&png[at + 4], len + 4));
    out.push_back({std::string(reinterpret_cast<const char*>(&png[at + 4]), 4), at + 8, len});
    at += 12 + len;
  }
  REQUIRE(at == png.size());
  return out;
}

// PNG specification, section 9: reconstruction of filtered bytes, spelled out per filter type.
std::vector<uint8_t> unfilter_by_the_spec(const std::vector<uint8_t>& raw, int w, int h, int bpp) {
  const size_t stride = size_t(w) * bpp;
  std::vector<uint8_t> px(stride * h);
  for (int y = 0; y < h; ++y) {
    const int type = raw[y * (stride + 1)];
    REQUIRE(type <= 4);
    for (size_t x = 0; x < stride; ++x) {
      const int filt = raw[y * (stride + 1) + 1 + x];
      const int a = x >= size_t(bpp) ? px[y * stride + x - bpp] : 0;
      const int b = y > 0 ? px[(y - 1) * stride + x] : 0;
      const int c = x >= size_t(bpp) && y > 0 ? px[(y - 1) * stride + x - bpp] : 0;
      int pred = 0;
      if (type == 1) pred = a;
      if (type == 2) pred = b;
      if (type == 3) pred = (a + b) >> 1;
      if (type == 4) {
        const int p = a + b - c, pa = std::abs(p - a), pb = std::abs(p - b), pc = std::abs(p - c);
        pred = (pa <= pb && pa <= pc) ? a : (pb <= pc) ? b : c;
      }
      px[y * stride + x] = uint8_t((filt + pred) & 0xFF);
    }
  }
  return px;
}

// The pixels of a PNG as read independently of udc/png.cpp (zlib uncompress + the spec).
std::vector<uint8_t> pixels_independently(const std::vector<uint8_t>& png, int& w, int& h, int& color_type) {
  std::vector<uint8_t> z;
  for (const Chunk& c : chunks_checked(png)) {
    if (c.type == "IHDR") {
      w = int(be32(&png[c.at]));
      h = int(be32(&png[c.at + 4]));
      REQUIRE(png[c.at + 8] == 8);
      color_type = png[c.at + 9];
    }
    if (c.type == "IDAT") z.insert(z.end(), png.begin() + long(c.at), png.begin() + long(c.at + c.len));
  }
  const int bpp = color_type == 0 ? 1 : color_type == 4 ? 2 : color_type == 2 ? 3 : 4;
  const size_t expected = size_t(h) * (1 + size_t(w) * bpp);
  std::vector<uint8_t> raw(expected + 1);  // one spare byte: a longer stream would fill it
  uLongf n = uLongf(raw.size());
  REQUIRE(uncompress(raw.data(), &n, z.data(), uLong(z.size())) == Z_OK);  // checks the Adler-32
  REQUIRE(n == expected);
  return unfilter_by_the_spec(raw, w, h, bpp);
}

std::vector<uint8_t> with_new_crc(std::vector<uint8_t> png, const Chunk& c) {
  const uint32_t crc = crc_bitwise(&png[c.at - 4], c.len + 4);
  for (int k = 0; k < 4; ++k) png[c.at + c.len + size_t(k)] = uint8_t(crc >> (24 - 8 * k));
  return png;
}

}  // namespace

TEST_CASE("png: the test's CRC-32 gives the standard check value", "[render][png]") {
  const std::string s = "123456789";
  REQUIRE(crc_bitwise(reinterpret_cast<const uint8_t*>(s.data()), s.size()) == 0xCBF43926u);
}

TEST_CASE("png: every channel count decodes back to the pixels, independently and by decode_png", "[render][png]") {
  Rng rng(7);
  for (int channels : {1, 2, 3, 4})
    for (const bool noisy : {false, true}) {
      INFO(channels << " channels, " << (noisy ? "noise" : "gradients"));
      const int w = 1 + 37 * channels, h = 29;  // odd sizes; noise exercises every filter choice
      std::vector<uint8_t> px(size_t(w) * h * channels);
      for (size_t i = 0; i < px.size(); ++i)
        px[i] = noisy ? uint8_t(rng.uniform_double() * 256) : uint8_t((i / channels) % w * 3 + (i % channels) * 50 + i / (w * channels));
      const std::vector<uint8_t> png = encode_png(w, h, channels, px.data());
      int dw = 0, dh = 0, ct = -1;
      REQUIRE(pixels_independently(png, dw, dh, ct) == px);
      REQUIRE(dw == w);
      REQUIRE(dh == h);
      REQUIRE(ct == (channels == 1 ? 0 : channels == 2 ? 4 : channels == 3 ? 2 : 6));
      const PngImage back = decode_png(png, "<test>");
      REQUIRE(back.width == w);
      REQUIRE(back.height == h);
      REQUIRE(back.channels == channels);
      REQUIRE(back.pixels == px);
      REQUIRE(encode_png(w, h, channels, px.data()) == png);  // same pixels, same bytes
    }
  REQUIRE_THROWS_AS(encode_png(0, 3, 3, nullptr), std::invalid_argument);
  REQUIRE_THROWS_AS(encode_png(2, 2, 5, nullptr), std::invalid_argument);
}

TEST_CASE("png: a rendered preview compresses to a fraction of its raw pixels", "[render][png]") {
  const TriMesh bunny = read_mesh(udc_test::mesh_dir() + "/npm_bunny.obj");
  const RgbImage img = render_mesh(bunny, 256);
  const std::vector<uint8_t> png = encode_png(img.width, img.height, 3, img.rgb.data());
  INFO(png.size() << " bytes for " << img.rgb.size() << " bytes of pixels");
  REQUIRE(png.size() * 5 < img.rgb.size());  // 8.9x here; the stored-block writer: 1.0x
  int w = 0, h = 0, ct = -1;
  REQUIRE(pixels_independently(png, w, h, ct) == img.rgb);
}

TEST_CASE("png: write_png is atomic, read_png reads it back, errors name the file", "[render][png]") {
  const uint8_t px[4] = {0, 64, 128, 255};
  const std::string path = std::string(std::getenv("TMPDIR") ? std::getenv("TMPDIR") : "/tmp") + "/genudc_test_png.png";
  write_png(path, 2, 2, 1, px);
  const PngImage img = read_png(path);
  std::remove(path.c_str());
  REQUIRE(img.pixels == std::vector<uint8_t>(px, px + 4));
  REQUIRE_THROWS_WITH(write_png("/nonexistent_dir_genudc/x.png", 2, 2, 1, px), Catch::Contains("/nonexistent_dir_genudc/x.png"));
  REQUIRE_THROWS_WITH(read_png("/nonexistent_dir_genudc/x.png"), Catch::Contains("/nonexistent_dir_genudc/x.png"));
}

TEST_CASE("png: damaged and unsupported files are refused with one clear message", "[render][png][hostile]") {
  std::vector<uint8_t> px(6 * 5 * 3);
  for (size_t i = 0; i < px.size(); ++i) px[i] = uint8_t(i * 7);
  const std::vector<uint8_t> good = encode_png(6, 5, 3, px.data());
  const std::vector<Chunk> c = chunks_checked(good);
  REQUIRE(c.size() == 3);
  const Chunk& ihdr = c[0];
  const Chunk& idat = c[1];
  auto refused = [](const std::vector<uint8_t>& bytes, const std::string& what) {
    INFO(what);
    REQUIRE_THROWS_WITH(decode_png(bytes, "img.png"), Catch::StartsWith("img.png: ") && Catch::Contains(what));
  };
  refused({}, "not a PNG file");
  refused(std::vector<uint8_t>(good.begin(), good.begin() + long(idat.at + 3)), "truncated");
  std::vector<uint8_t> flipped = good;
  flipped[idat.at + 2] ^= 0x10;
  refused(flipped, "IDAT fails its CRC check");
  refused(with_new_crc(flipped, idat), "image data");  // the CRC fixed, the zlib stream still damaged
  std::vector<uint8_t> palette = good;
  palette[ihdr.at + 9] = 3;
  refused(with_new_crc(palette, ihdr), "only 8-bit");
  std::vector<uint8_t> taller = good;
  taller[ihdr.at + 7] = 6;  // height 6: one row more than the data holds
  refused(with_new_crc(taller, ihdr), "the header needs");
  std::vector<uint8_t> filter = good;  // an unknown filter type in row 0, CRC and zlib stream redone
  {
    std::vector<uint8_t> raw(5 * (1 + 6 * 3));
    for (int y = 0; y < 5; ++y) std::memcpy(&raw[y * 19 + 1], &px[y * 18], 18);
    raw[0] = 9;
    std::vector<uint8_t> z(compressBound(uLong(raw.size())));
    uLongf n = uLongf(z.size());
    REQUIRE(compress2(z.data(), &n, raw.data(), uLong(raw.size()), 9) == Z_OK);
    std::vector<uint8_t> png(good.begin(), good.begin() + long(idat.at - 8));
    const uint8_t len[4] = {uint8_t(n >> 24), uint8_t(n >> 16), uint8_t(n >> 8), uint8_t(n)};
    png.insert(png.end(), len, len + 4);
    png.insert(png.end(), {'I', 'D', 'A', 'T'});
    png.insert(png.end(), z.begin(), z.begin() + long(n));
    png.insert(png.end(), 4, 0);
    png = with_new_crc(png, Chunk{"IDAT", idat.at, uint32_t(n)});
    png.insert(png.end(), good.end() - 12, good.end());  // IEND
    filter = png;
  }
  refused(filter, "unknown filter type 9");
}

TEST_CASE("png: an output name other than .png is refused before anything is written", "[render][png][hostile]") {
  const uint8_t px[4] = {0, 64, 128, 255};
  const std::string dir = std::string(std::getenv("TMPDIR") ? std::getenv("TMPDIR") : "/tmp");
  for (const std::string name : {"genudc_test_png.jpg", "genudc_test_png.png.jpeg", "genudc_test_png"}) {
    INFO(name);
    const std::string path = dir + "/" + name;
    std::remove(path.c_str());
    REQUIRE_THROWS_WITH(check_png_path(path), Catch::Contains(path) && Catch::Contains(".png"));
    REQUIRE_THROWS_WITH(write_png(path, 2, 2, 1, px), Catch::Contains(path) && Catch::Contains("only PNG"));
    std::FILE* f = std::fopen(path.c_str(), "rb");
    REQUIRE(f == nullptr);
  }
  REQUIRE_THROWS_WITH(check_png_path("out/x.jpg"), Catch::Contains("cannot write .jpg"));
  check_png_path("out/x.png");
  check_png_path("out.d/X.PNG");
}
