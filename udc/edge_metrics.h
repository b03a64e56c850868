// Sharp-feature fidelity as NDC reports it (czq142857/NDC eval_cd_nc_f1_ecd_ef1.py): edge Chamfer
// distance (ECD) and edge F-score (EF1) between the "edge samples" of two meshes.
//
// All lengths are in `unit` (NDC: meshes normalised to a unit bounding-box diagonal; the round trip
// passes the input's diagonal). A sample is an edge sample when some sample of the same mesh within
// radius 0.004 has a face normal with |cos| < 0.2 to its own (a crease sharper than ~78 degrees).
// ECD = mean squared nearest-neighbour distance from a's edge samples to b's plus the reverse (in
// unit^2); EF1 = F-score of those nearest-neighbour distances at 0.005. No edge samples on a:
// ECD 0, EF1 1 (NDC); none on b only: ECD undefined (NaN), EF1 0.
#pragma once
#include <cstdint>
#include <vector>

#include "mesh.h"

namespace genudc {

constexpr double kEdgeRadius = 0.004;     // neighbourhood of the crease test, in `unit`
constexpr double kEdgeMaxCos = 0.2;       // |cos| below this to a neighbour: a crease
constexpr double kEdgeFThreshold = 0.005;  // EF1 distance threshold, in `unit`

struct EdgeComparison {
  int64_t edge_samples_a = 0, edge_samples_b = 0;
  double ecd = 0;                     // unit^2 (NaN: b has no edge samples but a has)
  double precision = 0, recall = 0;   // at kEdgeFThreshold
  double f() const { return precision + recall > 0 ? 2 * precision * recall / (precision + recall) : 0.0; }
};

// Flags of the edge samples among `points` (unit normals `normals`, one per point).
std::vector<uint8_t> sharp_edge_samples(const std::vector<Vec3d>& points, const std::vector<Vec3d>& normals,
                                        double unit);

// a = reference (recall side). Parallel over points (OpenMP), deterministic.
EdgeComparison compare_sharp_edges(const std::vector<Vec3d>& pa, const std::vector<Vec3d>& na,
                                   const std::vector<Vec3d>& pb, const std::vector<Vec3d>& nb, double unit);

}  // namespace genudc
