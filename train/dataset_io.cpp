// Loading a dataset folder of .udc files (udc/udc_file.h).
#include <algorithm>
#include <filesystem>

#include "tensor/fileio.h"
#include "train/dataset.h"
#include "udc/udc_file.h"

namespace genudc {

namespace fs = std::filesystem;

std::vector<UdcGrid> load_udc_folder(const std::string& dir) {
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) throw FileError(dir, "not a directory");
  std::vector<std::string> paths;
  for (const auto& e : fs::recursive_directory_iterator(dir)) {
    if (e.path().extension() == ".udc") check_not_broken_symlink(e.path().string());
    if (e.is_regular_file() && !skip_stale_temporary(e.path().string()) && e.path().extension() == ".udc")
      paths.push_back(e.path().string());
  }
  std::sort(paths.begin(), paths.end());
  if (paths.empty()) throw FileError(dir, "no .udc files (run `genudc fit MESHES -o " + dir + "` first)");
  std::vector<UdcGrid> out;
  for (const std::string& p : paths) {
    UdcGrid g = load_udc(p);
    if (!out.empty() && g.X != out.front().X)
      throw FileError(p, "resolution " + std::to_string(g.X) + " differs from " + std::to_string(out.front().X) +
                             " of " + paths.front());
    g.name = fs::path(p).stem().string();
    out.push_back(std::move(g));
  }
  return out;
}

}  // namespace genudc
