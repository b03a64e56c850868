// An RGB image in memory (renders, plots, text) with the two drawing primitives plots need.
#pragma once
#include <cstdint>
#include <cstddef>
#include <vector>

namespace genudc {

struct RgbImage {
  int width = 0, height = 0;
  std::vector<uint8_t> rgb;  // (height, width, 3)
  RgbImage() = default;
  RgbImage(int w, int h) : width(w), height(h), rgb(size_t(w) * size_t(h) * 3, 255) {}  // white
  void set(int x, int y, const uint8_t c[3]);                     // clipped to the image
  void line(int x0, int y0, int x1, int y1, const uint8_t c[3]);  // Bresenham, clipped
};

}  // namespace genudc
