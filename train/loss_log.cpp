#include "train/loss_log.h"

#include <cstdio>
#include <cstdlib>
#include <sstream>
#include <stdexcept>

#include "tensor/fileio.h"

namespace genudc {

std::string round_trip(float v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.9g", double(v));
  return buf;
}

std::vector<std::string> split_fields(const std::string& s, char sep) {
  std::vector<std::string> out;
  std::string cur;
  std::istringstream in(s);
  while (std::getline(in, cur, sep)) out.push_back(cur);
  return out;
}

float parse_float_field(const std::string& s, const std::string& what) {
  char* end = nullptr;
  const float v = std::strtof(s.c_str(), &end);
  if (s.empty() || *end != '\0') throw std::invalid_argument(what + ": bad number '" + s + "'");
  return v;
}

std::vector<std::string> loss_extra_names(const std::string& stage) {
  if (stage == "vae") return {"recon", "kl"};
  return {};
}

std::string loss_log_csv(const std::string& stage, const std::vector<LossRow>& log) {
  std::string s = "step,loss,lr,grad_norm";
  for (const std::string& n : loss_extra_names(stage)) s += "," + n;
  s += "\n";
  for (const LossRow& r : log) {
    s += std::to_string(r.step) + "," + round_trip(r.loss) + "," + round_trip(r.lr) + "," + round_trip(r.grad_norm);
    for (float e : r.extra) s += "," + round_trip(e);
    s += "\n";
  }
  return s;
}

std::vector<LossRow> parse_loss_log_csv(const std::string& text, const std::string& path) {
  std::vector<LossRow> log;
  const std::vector<std::string> lines = split_fields(text, '\n');
  for (size_t i = 1; i < lines.size(); ++i) {  // line 0 is the header
    if (lines[i].empty()) continue;
    const std::string where = "metadata 'loss_log' line " + std::to_string(i + 1);
    const std::vector<std::string> f = split_fields(lines[i], ',');
    if (f.size() < 4) throw FileError(path, where + ": fewer than 4 fields");
    LossRow r;
    char* end = nullptr;
    r.step = std::strtoll(f[0].c_str(), &end, 10);
    if (f[0].empty() || *end != '\0') throw FileError(path, where + ": bad step '" + f[0].substr(0, 40) + "'");
    try {
      r.loss = parse_float_field(f[1], where);
      r.lr = parse_float_field(f[2], where);
      r.grad_norm = parse_float_field(f[3], where);
      for (size_t k = 4; k < f.size(); ++k) r.extra.push_back(parse_float_field(f[k], where));
    } catch (const std::invalid_argument& e) {
      throw FileError(path, e.what());
    }
    log.push_back(r);
  }
  return log;
}

}  // namespace genudc
