// Helpers shared by the tests/test_udc_*.cpp files: the bundled real meshes and scratch folders.
#pragma once
#include <algorithm>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <random>
#include <string>
#include <vector>

namespace udc_test {

inline std::string mesh_dir() { return std::string(GENUDC_SHARED_DIR) + "/data/meshes"; }

// Every bundled mesh file (sorted), OBJ/OFF/PLY/STL only.
inline std::vector<std::string> bundled_meshes() {
  std::vector<std::string> out;
  for (const auto& e : std::filesystem::directory_iterator(mesh_dir())) {
    std::string ext = e.path().extension().string();
    for (char& c : ext) c = char(std::tolower(static_cast<unsigned char>(c)));
    if (ext == ".obj" || ext == ".off" || ext == ".ply" || ext == ".stl") out.push_back(e.path().string());
  }
  std::sort(out.begin(), out.end());
  return out;
}

inline bool quick() { return std::getenv("GENUDC_QUICK") != nullptr; }

// A fresh, empty scratch folder removed when the object dies.
struct TempDir {
  std::filesystem::path path;
  TempDir() {
    std::random_device rd;
    path = std::filesystem::temp_directory_path() / ("genudc_udc_test_" + std::to_string(rd()) + std::to_string(rd()));
    std::filesystem::create_directories(path);
  }
  ~TempDir() {
    std::error_code ec;
    std::filesystem::remove_all(path, ec);
  }
  std::string file(const std::string& name) const { return (path / name).string(); }
  std::string write(const std::string& name, const std::string& bytes) const {
    const std::string p = file(name);
    std::ofstream(p, std::ios::binary) << bytes;
    return p;
  }
};

}  // namespace udc_test
