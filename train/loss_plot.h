// A loss curve as a PNG (udc/png.h): per-step loss in light grey, its moving average in blue, log-scale
// y axis with grid lines at the powers of ten, written atomically. Used by `genudc train` (next to the
// CSV log) and by the demo.
#pragma once
#include <string>
#include <vector>

namespace genudc {

// losses[i] = loss of step i + 1; non-positive or non-finite values are skipped.
void write_loss_plot(const std::string& png_path, const std::vector<float>& losses, int width = 640, int height = 360);

}  // namespace genudc
