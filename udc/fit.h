// Mesh -> UDC fitting.
//
// 1. Normalisation: the bounding box is centred in the grid and its longest side scaled to
//    X - 2 * kFitMarginCells, so all geometry stays off the boundary (non-inner) edges.
// 2. Exact triangle / grid-line intersections. Grid coordinates are snapped to a fixed-point lattice
//    (2^-20 cell), so the 2D point-in-triangle orientation tests and the position along the line are
//    computed exactly in integers. Ties use simulation of simplicity: every decision is made for the
//    mesh translated by an infinitesimal (e_x >> e_y >> e_z > 0). A lattice line through a shared
//    triangle edge or vertex hits exactly one triangle on either side, a crossing exactly on a grid
//    node goes to the one edge the moved mesh crosses, and a closed surface stays closed. A triangle
//    parallel to a line (zero projected area) never hits it.
// 3. Per cube, the QEF  sum_t (n_t . (v - p_t))^2  over the crossings on its 12 edges, solved with an
//    Eigen 3x3 eigen-decomposition around the mass point (directions with tiny eigenvalues are
//    dropped), then regularised toward the mass point (smallest lambda, by bisection) until the vertex
//    lies in [kFitInset, 1 - kFitInset]^3 — strictly inside the cube.
// Cost: O(faces + crossings), crossings ~ surface area in cells^2, so linear in faces + X^2.
#pragma once
#include <string>

#include "mesh.h"
#include "udc_grid.h"

namespace genudc {

constexpr double kFitMarginCells = 1.5;   // empty cells kept around the bounding box (each side)
constexpr double kFitInset = 1.0 / 1024;  // vertices stay this far (cell units) inside their cube
constexpr int kFitMaxResolution = 512;    // fixed-point products stay inside int64 up to here
constexpr double kFitQefCutoff = 0.05;    // default FitOptions::qef_cutoff

// The transform that centres the bounding box of `mesh` in a grid of resolution X with the margin.
// Throws FileError (naming mesh.source) for a mesh of zero extent.
UdcTransform normalization_for(const TriMesh& mesh, int X);

struct FitOptions {
  // Thin shells (udc/thin_shell.h): parallel sheets closer than this many cells are moved onto their
  // common mid-surface before the crossings are computed. 0 = off: the exact crossings of the input.
  double thin_shell_cells = 0;
  // Shells between thin_shell_cells and this many cells thick are pushed apart to this thickness
  // instead (so every line crosses them on two edges); 0 = off.
  double thick_shell_cells = 0;
  // Eigen-directions of a cube's QEF (sum n n^T of its crossings) below this fraction of the largest
  // eigenvalue are dropped (the vertex keeps the mass point along them). With two normals at angle
  // theta the small eigenvalue is tan^2(theta / 2) of the large one: 0.05 drops creases below 25
  // degrees, 0.01 below 11. In (0, 1); changes V only, never F.
  double qef_cutoff = kFitQefCutoff;
  // After the QEF: this many rounds of vertex optimisation against the input (udc/optimize_v.h, the other
  // settings at their defaults); 0 = off. Changes V only, never F; costs ~0.5 s per mesh at 64³ with
  // 10 rounds (~200x the fit).
  int optimize_rounds = 0;
};

struct FitStats {
  int64_t thin_votes = 0;      // close parallel crossing pairs found (FitOptions::thin_shell_cells)
  int64_t thin_moved = 0;      // mesh vertices moved onto a mid-surface
  int64_t crossings = 0;      // triangle/edge intersections found
  int64_t crossings_axis[3] = {0, 0, 0};  // of them on x, y, z edges
  int64_t flagged_edges = 0;  // edges with F = 1
  int64_t used_cubes = 0;     // cubes with at least one crossing on their edges
};

// Fits `mesh` at resolution X (2..512) with normalization_for(mesh, X).
UdcGrid fit_udc(const TriMesh& mesh, int X, FitStats* stats = nullptr, const FitOptions& options = {});
// Fits with a given transform (re-fitting an extracted mesh, grid-unit meshes: scale 1, offset 0).
// Geometry outside the grid is ignored; throws std::invalid_argument when a vertex a face uses lies
// absurdly far away (vertices no face uses are not geometry: never checked, never snapped).
// The one-to-one property (docs/udc.md) is that of this exact fit (options off): re-fitting an
// extraction gives back its F.
UdcGrid fit_udc_with(const TriMesh& mesh, int X, const UdcTransform& transform, FitStats* stats = nullptr,
                     const FitOptions& options = {});
// The same, writing into `out` and reusing its buffers (batch fitting and benchmarks: fresh pages
// cost more than the fit itself on some machines). Scratch memory is kept per thread.
void fit_udc_into(const TriMesh& mesh, int X, const UdcTransform& transform, UdcGrid& out,
                  FitStats* stats = nullptr, const FitOptions& options = {});

}  // namespace genudc
