// The loss log of a training stage: one row per update, kept in the checkpoint's "loss_log" metadata
// and in RUN_DIR/<stage>_loss.csv as "step,loss,lr,grad_norm[,extra names]", floats in round-trip form.
#pragma once
#include <cstdint>
#include <string>
#include <vector>

namespace genudc {

struct LossRow {
  int64_t step = 0;  // 1-based: the loss of the step that made `step` updates
  float loss = 0, lr = 0, grad_norm = 0;
  std::vector<float> extra;  // stage-specific (vae: recon, kl)
};

// The names of a stage's extra loss columns (vae: recon, kl; the others none).
std::vector<std::string> loss_extra_names(const std::string& stage);

// The CSV text of a loss log.
std::string loss_log_csv(const std::string& stage, const std::vector<LossRow>& log);
// The rows of a loss-log text read from `path` (the header line is skipped); FileError naming the
// file and the line for a bad row.
std::vector<LossRow> parse_loss_log_csv(const std::string& text, const std::string& path);

// Text helpers shared by the checkpoint metadata writers:
std::string round_trip(float v);                                         // "%.9g": reads back exactly
std::vector<std::string> split_fields(const std::string& s, char sep);   // "a,,b" -> {"a", "", "b"}
float parse_float_field(const std::string& s, const std::string& what);  // std::invalid_argument naming `what`

}  // namespace genudc
