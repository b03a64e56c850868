// Point clouds for the metrics: reading (.npy N x 3 float32/float64, .xyz text), normalisations, and
// the pairwise-matrix driver every distance shares.
#pragma once
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "udc/surface_sample.h"

namespace genudc {

class Progress;

using PointCloud = std::vector<Vec3f>;

// .npy (version 1/2/3 header, '<f4' or '<f8', C order, shape (N, 3)) or .xyz (one "x y z" per line,
// '#' comments, extra columns such as normals ignored). Throws FileError "<path>: <problem>" for a bad
// header, dtype, shape, truncation, a non-numeric line or a non-finite value.
// Coordinates are checked as float32 (the type the metrics use): finite and |x| <= kMaxPointCoordinate.
PointCloud read_point_cloud(const std::string& path);
// The same parse on bytes already in memory (read_point_cloud reads the file, then calls this; the fuzz
// target feeds it directly). `npy` selects the format; errors name `source`.
PointCloud parse_point_cloud(const std::vector<uint8_t>& bytes, bool npy, const std::string& source);
constexpr float kMaxPointCoordinate = 1e12f;  // well inside chamfer_prepare's 1e15 padding
// Entry guard of the metrics: throws std::invalid_argument "<what>: point i has a coordinate that is
// NaN, infinite or beyond 1e12" (the loaders already refuse such files; this catches computed clouds).
void check_cloud(const PointCloud& pc, const char* what);
bool is_point_cloud_path(const std::string& path);  // by extension: .npy / .xyz

// Normalisations (per shape). paper: meshes into [-0.5, 0.5] (bbox centre, max extent 1), point clouds
// into [-1, 1] (bbox centre, max extent 2).
enum class Normalization { none, bbox, max_extent, unit_sphere, paper };
Normalization parse_normalization(const std::string& name);  // throws std::invalid_argument
const char* normalization_name(Normalization n);
// What the normalisation does to one cloud; `from_mesh` selects the paper rule.
//   bbox: bbox centre at 0, max half-extent 1 ([-1, 1]); max_extent: bbox centre at 0, max extent 1;
//   unit_sphere: bbox centre at 0, farthest point at distance 1.
void normalize_cloud(PointCloud& pc, Normalization n, bool from_mesh);

// D (na x nb, row-major) with D[i * nb + j] = dist(i, j), pairs spread over OpenMP threads with a
// static schedule (each entry computed by exactly one deterministic call). symmetric: na == nb and
// dist(i, j) == dist(j, i): only i < j is computed, mirrored, and the diagonal is 0. Under MPI a
// collective (tensor/distributed.h): each rank computes a contiguous share of the pairs, all get D.
std::vector<double> pairwise_matrix(int na, int nb, bool symmetric, const std::function<double(int, int)>& dist,
                                    Progress* progress = nullptr);

}  // namespace genudc
