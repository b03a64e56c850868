// `genudc bench plot -o PNG [--title T] [--stage vae|diffusion|refiner] NAME=LOSS_CSV...`: the loss
// curves of several runs (RUN_DIR/<stage>_loss.csv, genudc train) on one plot (train/loss_plot.h),
// e.g. fp32 and bf16 runs of two seeds each (docs/training.md, "bf16 mixed precision").
#include <cstdio>
#include <memory>

#include "cli/command.h"
#include "tensor/fileio.h"
#include "train/loss_log.h"
#include "train/loss_plot.h"

namespace {

struct PlotOptions {
  std::string out, title, stage = "vae";
  std::vector<std::string> runs;  // NAME=CSV
};

void run_plot(const PlotOptions& o) {
  std::vector<genudc::LossSeries> series;
  for (const std::string& r : o.runs) {
    const size_t eq = r.find('=');
    if (eq == std::string::npos || eq == 0) throw std::invalid_argument("'" + r + "': expected NAME=LOSS_CSV");
    const std::string path = r.substr(eq + 1);
    genudc::LossSeries s{r.substr(0, eq), {}};
    for (const genudc::LossRow& row : genudc::parse_loss_log_csv(genudc::read_file_text(path), path))
      s.losses.push_back(row.loss);
    series.push_back(std::move(s));
  }
  genudc::LossPlotLabels labels = genudc::stage_loss_labels(o.stage);
  if (!o.title.empty()) labels.title = o.title;
  genudc::write_loss_plot(o.out, series, labels);
  std::printf("wrote %s (%zu curves)\n", o.out.c_str(), series.size());
}

genudc::CommandRegistrar reg("bench", "plot", "Loss curves of several training runs on one PNG",
                             [](CLI::App& cmd) {
                               auto o = std::make_shared<PlotOptions>();
                               cmd.add_option("runs", o->runs, "NAME=LOSS_CSV (RUN_DIR/<stage>_loss.csv), one per curve")
                                   ->required();
                               cmd.add_option("-o,--out", o->out, "PNG to write")->required();
                               cmd.add_option("--title", o->title, "Title (default: the stage's)");
                               cmd.add_option("--stage", o->stage, "Stage of the logs: axis labels")
                                   ->check(CLI::IsMember({"vae", "diffusion", "refiner"}));
                               cmd.callback([o] { run_plot(*o); });
                             });

}  // namespace
