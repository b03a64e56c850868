// Text on RGB images with a built-in 5x7 bitmap font (digits, capital letters, a few signs; lower case
// is drawn as capitals, other characters as blanks): axis labels, tick labels and titles of plots.
#pragma once
#include <cstdint>
#include <string>

#include "image.h"

namespace genudc {

// Each glyph is 5 x 7 pixels plus 1 pixel of spacing, all times `scale`.
int text_width(const std::string& s, int scale = 1);
constexpr int text_height(int scale = 1) { return 7 * scale; }
// Top-left corner at (x, y).
void draw_text(RgbImage& img, int x, int y, const std::string& s, const uint8_t color[3], int scale = 1);
// Turned 90 degrees counter-clockwise (read bottom to top, as a y-axis label): the first glyph's
// bottom-left corner at (x, y), the text runs upwards.
void draw_text_vertical(RgbImage& img, int x, int y, const std::string& s, const uint8_t color[3], int scale = 1);

}  // namespace genudc
