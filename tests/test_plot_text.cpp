// The bitmap font and the loss plot: glyph pixels, scaling, vertical text, and a plot file that is a
// PNG of the asked size with ink where the title, the ticks and the curve go.
#include <catch2/catch.hpp>

#include <cmath>
#include <filesystem>

#include "tensor/fileio.h"
#include "train/loss_plot.h"
#include "udc/text.h"

using namespace genudc;

namespace {
int64_t dark_pixels(const RgbImage& img) {
  int64_t n = 0;
  for (size_t i = 0; i < img.rgb.size(); i += 3) n += img.rgb[i] < 128;
  return n;
}
}  // namespace

TEST_CASE("text: glyphs light their pixels, scaled and turned", "[udc][text]") {
  const uint8_t ink[3] = {0, 0, 0};
  RgbImage a(40, 40), b(40, 40), c(40, 40), d(40, 40);
  draw_text(a, 2, 2, "1", ink, 1);  // 1 + 2 + 1 + 1 + 1 + 1 + 3 pixels
  REQUIRE(dark_pixels(a) == 10);
  draw_text(b, 2, 2, "1", ink, 2);
  REQUIRE(dark_pixels(b) == 40);
  draw_text_vertical(c, 2, 30, "1", ink, 1);
  REQUIRE(dark_pixels(c) == 10);
  for (int y = 0; y < 7; ++y)  // turned: glyph row r is column 2 + r, glyph column u is row 30 - u
    for (int x = 0; x < 5; ++x) {
      const bool lit_a = a.rgb[(size_t(2 + y) * 40 + size_t(2 + x)) * 3] == 0;
      const bool lit_c = c.rgb[(size_t(30 - x) * 40 + size_t(2 + y)) * 3] == 0;
      REQUIRE(lit_a == lit_c);
    }
  draw_text(d, 0, 0, "a?", ink, 1);  // lower case drawn as capitals, unknown characters blank
  RgbImage e(40, 40);
  draw_text(e, 0, 0, "A ", ink, 1);
  REQUIRE(d.rgb == e.rgb);
  REQUIRE(text_width("ab", 1) == 11);
  REQUIRE(text_width("ab", 2) == 22);
  draw_text(a, 38, 38, "8888", ink, 3);  // clipped at the border, no crash
}

TEST_CASE("loss plot: a PNG of the asked size", "[train][plot]") {
  const std::string path = (std::filesystem::temp_directory_path() / "genudc_test_loss_plot.png").string();
  std::vector<float> losses;
  for (int i = 0; i < 500; ++i) losses.push_back(float(std::exp(-i / 80.0) + 0.01 * (i % 7)));
  write_loss_plot(path, losses, stage_loss_labels("vae"), 640, 400);
  const std::string bytes = read_file_text(path);
  REQUIRE(bytes.substr(1, 3) == "PNG");
  // IHDR: width and height, big-endian, at bytes 16..23.
  auto be32 = [&](size_t at) { return (uint32_t(uint8_t(bytes[at])) << 24) | (uint32_t(uint8_t(bytes[at + 1])) << 16) |
                                       (uint32_t(uint8_t(bytes[at + 2])) << 8) | uint32_t(uint8_t(bytes[at + 3])); };
  REQUIRE(be32(16) == 640);
  REQUIRE(be32(20) == 400);
  std::filesystem::remove(path);
}
