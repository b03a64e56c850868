#include "image.h"

#include <cstdlib>

namespace genudc {

void RgbImage::set(int x, int y, const uint8_t c[3]) {
  if (x < 0 || y < 0 || x >= width || y >= height) return;
  for (int k = 0; k < 3; ++k) rgb[(size_t(y) * size_t(width) + size_t(x)) * 3 + size_t(k)] = c[k];
}

void RgbImage::line(int x0, int y0, int x1, int y1, const uint8_t c[3]) {
  const int dx = std::abs(x1 - x0), dy = -std::abs(y1 - y0), sx = x0 < x1 ? 1 : -1, sy = y0 < y1 ? 1 : -1;
  int err = dx + dy;
  for (;;) {
    set(x0, y0, c);
    if (x0 == x1 && y0 == y1) return;
    const int e2 = 2 * err;
    if (e2 >= dy) {
      err += dy;
      x0 += sx;
    }
    if (e2 <= dx) {
      err += dx;
      y0 += sy;
    }
  }
}

}  // namespace genudc
