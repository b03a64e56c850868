// A loss curve as a PNG (udc/png.h), written atomically: per-step loss in light grey, its moving
// average in blue, with a title, axis labels and tick labels. The y axis is logarithmic (ticks at
// 1, 2, 5 x powers of ten) when the moving average spans more than a decade, linear otherwise.
// Used by `genudc train` (next to the CSV log), by the demo and by `genudc bench plot` (several runs).
#pragma once
#include <string>
#include <vector>

namespace genudc {

struct LossPlotLabels {
  std::string title = "training loss";
  std::string y_label = "loss";
  std::string x_label = "step";
};

// The labels `genudc train` writes for a stage ("vae", "diffusion", "refiner"): what the loss is.
LossPlotLabels stage_loss_labels(const std::string& stage);

// losses[i] = loss of step i + 1; non-positive or non-finite values are skipped.
void write_loss_plot(const std::string& png_path, const std::vector<float>& losses, const LossPlotLabels& labels = {},
                     int width = 800, int height = 480);

// Several runs on one plot (e.g. fp32 and bf16, two seeds each): the moving average of each series in
// its own colour (blue, light blue, red, orange, green, purple), the names as the legend, the y range
// that of the averages. One series draws as above.
struct LossSeries {
  std::string name;           // legend text
  std::vector<float> losses;  // losses[i] = loss of step i + 1
};
void write_loss_plot(const std::string& png_path, const std::vector<LossSeries>& series, const LossPlotLabels& labels = {},
                     int width = 800, int height = 480);

}  // namespace genudc
