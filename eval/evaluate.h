// The whole evaluation protocol behind `genudc eval`: load two sets of shapes, sample and normalise
// them, compute the requested distance matrices (gen-gen, ref-ref, gen-ref) and the set metrics.
#pragma once
#include <cstdint>
#include <map>
#include <set>
#include <string>
#include <vector>

#include "emd.h"
#include "lfd.h"
#include "pointcloud.h"

namespace genudc {

struct EvalProtocol {
  int points = 2048;
  std::set<std::string> metrics = {"cd", "emd", "lfd", "jsd"};
  Normalization norm = Normalization::paper;
  uint64_t seed = 0;
  EmdMethod emd = EmdMethod::auction;
  LfdOptions lfd;
  int up_axis = 1;  // for "upright" (eval/shape_quality.h)
};

// A set of shapes: every mesh (OBJ/OFF/PLY/STL), .udc grid or point cloud (.npy/.xyz) of a folder,
// sorted by name. Meshes are sampled (area-weighted, seeded per shape) and kept for LFD.
struct EvalSet {
  std::string name;                  // "gen" / "ref"
  std::vector<std::string> paths;
  std::vector<PointCloud> clouds;    // normalised, `points` each
  std::vector<TriMesh> meshes;       // empty entries for point-cloud inputs
  std::vector<bool> from_mesh;
};

// A mesh file (.obj .off .ply .stl) or a .udc grid, extracted to its mesh (udc/extract.h, in the
// input's units). Throws FileError naming the file.
TriMesh read_shape_mesh(const std::string& path);
bool is_shape_mesh_file(const std::string& path);  // mesh or .udc, by extension

std::vector<std::string> list_shape_files(const std::string& dir);  // throws FileError if none
// Removes the .udc grids with no flagged edge (a generator's empty sample: it has no surface to sample)
// from `paths` and returns them; the caller reports them as failures beside the metrics.
std::vector<std::string> drop_empty_grids(std::vector<std::string>& paths);
// Reads, samples and normalises. `tag` separates the seeds of the two sets.
EvalSet load_eval_set(const std::string& name, const std::vector<std::string>& paths, const EvalProtocol& p, uint64_t tag,
                      bool progress);
// The same for shapes already in memory (benchmarks, tests).
EvalSet make_eval_set(const std::string& name, const std::vector<TriMesh>& meshes, const EvalProtocol& p, uint64_t tag);

struct EvalResult {
  std::map<std::string, double> values;   // mmd_cd, cov_cd, nna_cd, ..., jsd (unscaled, fractions)
  std::map<std::string, double> seconds;  // time per stage
};

EvalResult evaluate(const EvalSet& gen, const EvalSet& ref, const EvalProtocol& p, bool progress);

// The paper-style table (MMD-CD x10^3, MMD-EMD x10, MMD-LFD, COV %, 1-NNA %, JSD x10^3).
std::string format_table(const EvalResult& r, const std::string& row_name);

}  // namespace genudc
