// Vertex optimisation against the input mesh (opt-in, FitOptions::optimize_rounds): keeps F, moves each
// cube's vertex V inside its cube to raise what the round-trip metric measures (docs/udc.md,
// "Session 10: how far can V go"). The QEF vertex of the exact fit only sees the crossings on the
// cube's own edges; this sees the whole input surface, rims and bars included.
//
// Loss, in grid units (cells), for the extraction x(V) of the grid (udc/extract.h):
//   0.5 / n  sum over input samples s   [w_d |q_s - s|^2 + w_n (1 - |n_g . m_s|)]
// + 0.5 / n  sum over output samples p  [w_d |p - c_p|^2 + w_n (1 - |n_f . m_h|)]
// s: area-weighted samples of the input (normal m_s), q_s its closest point on the extraction (on
// face g with normal n_g); p: samples of the extraction (on face f), c_p its closest input point (on
// face h). Each round recomputes the correspondences (closest points, ICP-like) and takes Adam steps
// on the vertex positions with them fixed; every vertex is clamped into [kFitInset, 1 - kFitInset]^3 of
// its cube after each step, so the one-to-one property and F are untouched. The loss is measured
// before every round and after the last (each time on that round's output samples); the V of the
// lowest one is kept (never worse than the fit's V by this loss; the round trip's NC or Chamfer on one
// mesh can still fall, docs/udc.md). Deterministic for a seed (the closest-point queries run in parallel, each writing
// its own slot). Cost ~ rounds x 2 samples closest-point queries: ~0.5 s per mesh at 64^3 with 10
// rounds, ~200x the fit.
#pragma once
#include <cstdint>

#include "mesh.h"
#include "udc_grid.h"

namespace genudc {

struct VertexOptimizeOptions {
  int rounds = 10;          // correspondence rounds (0 = off)
  int steps = 10;           // Adam steps per round
  int samples = 20000;      // per direction and round
  double distance_weight = 1.0;  // w_d, per squared cell
  double normal_weight = 1.0;    // w_n
  double step_cells = 0.01;      // Adam step size, cells
  uint64_t seed = 1001;          // input samples Rng(seed), output samples of round r Rng(seed + 1 + r)
};

struct VertexOptimizeStats {
  double loss_fit = 0;   // the loss of the fitted V
  double loss_kept = 0;  // ... of the V kept (<= loss_fit)
  int kept_round = 0;    // 0 = the fitted V, r = after round r
};

// Optimises grid.V in place; `mesh` is the mesh the grid was fitted from (grid.transform maps it to the
// grid). A grid without flagged edges or a mesh without area is left as it is. Throws
// std::invalid_argument for rounds < 0, steps or samples < 1, negative / non-finite / all-zero weights,
// a step outside (0, 0.5] cells.
VertexOptimizeStats optimize_vertices(const TriMesh& mesh, UdcGrid& grid, const VertexOptimizeOptions& options = {});

}  // namespace genudc
