// Fit -> extract -> distance to the input: the fidelity measure of the UDC representation, shared by
// `genudc roundtrip`, `genudc bench fit` and the tests.
#pragma once
#include <cstdint>

#include "extract.h"
#include "mesh.h"
#include "surface_distance.h"

namespace genudc {

struct RoundTripResult {
  int X = 0;
  int64_t faces_in = 0, faces_out = 0, vertices_out = 0, flagged_edges = 0;
  double fit_ms = 0, extract_ms = 0, distance_ms = 0;
  double longest_side = 0, diagonal = 0;  // of the input's bounding box, input units
  ChamferResult chamfer;                  // input units
  // Chamfer-L1 in cells of this resolution (longest side / X) and in cells of 64^3 (longest side / 64).
  double l1_cells() const { return chamfer.l1() / (longest_side / X); }
  double l1_cells64() const { return chamfer.l1() / (longest_side / 64); }
  // Normalised to a unit bounding-box diagonal: Chamfer-L1 and squared Chamfer (sum of both means).
  double l1_diag() const { return chamfer.l1() / diagonal; }
  double l2_diag() const { return chamfer.l2() / (diagonal * diagonal); }
};

// `n_points` seeded samples per direction; extraction in input units with `options`.
RoundTripResult roundtrip(const TriMesh& mesh, int X, int n_points, uint64_t seed, ExtractOptions options = {});

}  // namespace genudc
