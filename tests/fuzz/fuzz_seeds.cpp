// Writes the seed corpora of the fuzz targets (checkpoints and run configs: fuzz_seeds_nn.cpp) with the project's own writers (plus a few tiny
// hand-written variants the writers never produce: ASCII PLY, OFF, STL, .xyz, .npy).
// Usage: fuzz_seeds OUT_DIR  -> OUT_DIR/<target>/<seed files>
#include <filesystem>
#include <string>

#include "../npy_bytes.h"
#include "tensor/fileio.h"
#include "udc/mesh_io.h"
#include "udc/udc_file.h"

namespace fs = std::filesystem;
using namespace genudc;

namespace {

using genudc::testing::npy_bytes;

}  // namespace

int main(int argc, char** argv) {
  if (argc != 2) return 2;
  const fs::path out = argv[1];
  for (const char* t : {"mesh_obj", "mesh_off", "mesh_ply", "mesh_stl", "udc", "pointcloud"})
    fs::create_directories(out / t);
  auto put = [&](const char* target, const char* name, const std::string& bytes) {
    write_file_atomic((out / target / name).string(), bytes);
  };

  TriMesh tet;
  tet.vertices = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {0, 0, 1}};
  tet.faces = {{0, 2, 1}, {0, 1, 3}, {0, 3, 2}, {1, 2, 3}};
  put("mesh_obj", "tet.obj", mesh_to_obj(tet));
  put("mesh_obj", "quad.obj", "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nvt 0 0\nvn 0 0 1\nf 1/1/1 2//1 3 -1\n# c\n");
  const std::vector<uint8_t> ply = mesh_to_ply(tet);
  put("mesh_ply", "tet_le.ply", std::string(ply.begin(), ply.end()));
  put("mesh_ply", "tet_ascii.ply",
      "ply\nformat ascii 1.0\ncomment x\nelement vertex 4\nproperty float x\nproperty float y\nproperty float z\n"
      "property uchar red\nelement face 2\nproperty list uchar int vertex_indices\nend_header\n"
      "0 0 0 1\n1 0 0 2\n0 1 0 3\n0 0 1 4\n3 0 1 2\n4 0 1 2 3\n");
  put("mesh_ply", "be.ply",
      std::string("ply\nformat binary_big_endian 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
                  "property float z\nelement face 1\nproperty list uchar uint vertex_indices\nend_header\n") +
          std::string("\0\0\0\0\0\0\0\0\0\0\0\0\x3f\x80\0\0\0\0\0\0\0\0\0\0\0\0\0\0\x3f\x80\0\0\0\0\0\0", 36) +
          std::string("\x03\0\0\0\0\0\0\0\x01\0\0\0\x02", 13));
  put("mesh_off", "tet.off", "OFF\n4 4 0\n0 0 0\n1 0 0\n0 1 0\n0 0 1\n3 0 2 1\n3 0 1 3\n3 0 3 2\n3 1 2 3\n");
  put("mesh_off", "quad.coff", "COFF 4 1 0\n0 0 0 1 1 1 1\n1 0 0 1 1 1 1\n1 1 0 1 1 1 1\n0 1 0 1 1 1 1\n4 0 1 2 3 255 0 0\n");
  put("mesh_stl", "tri_ascii.stl",
      "solid t\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\nvertex 0 1 0\nendloop\nendfacet\nendsolid t\n");
  std::string stl(80, ' ');
  stl += std::string("\x01\0\0\0", 4) + std::string(12, '\0');
  const float tri[9] = {0, 0, 0, 1, 0, 0, 0, 1, 0};
  stl += std::string(reinterpret_cast<const char*>(tri), 36) + std::string(2, '\0');
  put("mesh_stl", "tri_binary.stl", stl);

  UdcGrid g;
  g.X = 4;
  g.F.assign(g.cells() * 3, 0);
  g.V.assign(g.cells() * 3, 0.5f);
  g.F[g.at(0, 1, 1, 1)] = 1;
  g.transform.scale = 2.5;
  g.transform.offset = {0.5, 0.25, 0.125};
  g.source = "tet.obj";
  save_udc((out / "udc" / "grid4.udc").string(), g);

  put("pointcloud", "a.xyz", "# x y z\n0 0 0\n1 2 3 0 0 1\n-1.5e-3, 2, 4\n");
  const float f4[6] = {0, 0, 0, 1, 2, 3};
  const double f8[3] = {0.5, -0.25, 1e3};
  put("pointcloud", "f4.npy", npy_bytes("<f4", "(2, 3)", std::string(reinterpret_cast<const char*>(f4), sizeof f4)));
  put("pointcloud", "f8.npy", npy_bytes("<f8", "(1, 3)", std::string(reinterpret_cast<const char*>(f8), sizeof f8)));
  return 0;
}
