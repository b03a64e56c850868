#include "train/run_folder.h"

#include <filesystem>

#include "tensor/fileio.h"

namespace genudc {

namespace fs = std::filesystem;

std::string checkpoint_path(const std::string& run_dir, const std::string& stage) {
  return (fs::path(run_dir) / (stage + ".ckpt")).string();
}
std::string loss_csv_path(const std::string& run_dir, const std::string& stage) {
  return (fs::path(run_dir) / (stage + "_loss.csv")).string();
}
std::string loss_plot_path(const std::string& run_dir, const std::string& stage) {
  return (fs::path(run_dir) / (stage + "_loss.png")).string();
}
std::string latent_cache_path(const std::string& run_dir) { return (fs::path(run_dir) / "latents.safetensors").string(); }

void check_run_dir(const RunConfig& cfg, const std::string& run_dir) {
  fs::create_directories(run_dir);
  const std::string path = (fs::path(run_dir) / "config.json").string();
  const std::string text = run_config_to_json_text(cfg);
  if (fs::exists(path)) {
    if (run_config_to_json_text(load_run_config(path)) != text)
      throw FileError(path, "this run folder was made with a different config; use a new --out folder");
    return;
  }
  write_file_atomic(path, text);
}

}  // namespace genudc
