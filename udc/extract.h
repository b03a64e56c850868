// UDC -> mesh extraction, as NDC's cutils.pyx::dual_contouring_undc: one vertex per cube touching a
// flagged inner edge, at (i, j, k) + V[:, i, j, k]; two triangles per flagged inner edge over the 4
// cubes around it. Only vertices that faces use are emitted, numbered in (i, j, k) order. Flags on
// non-inner (padding) edges are ignored.
#pragma once
#include "mesh.h"
#include "udc_grid.h"

namespace genudc {

struct ExtractOptions {
  // Reorient triangles so that each component is consistently wound (breadth-first over edges shared
  // by exactly two triangles; the component's normals point outwards, by signed volume).
  // Off: the reference's fixed winding, normal along +axis of the quad's edge.
  bool orient = false;
  // Split each quad along its shorter diagonal instead of the fixed (-1,-1)-(0,0) one.
  bool shape_diagonal = false;
  // Positions in grid units instead of the input's units (grid.transform inverted).
  bool grid_units = false;
};

TriMesh extract_mesh(const UdcGrid& grid, const ExtractOptions& options = {});

// Makes the winding of `mesh` consistent per edge-connected component (see ExtractOptions::orient).
void orient_components(TriMesh& mesh);

}  // namespace genudc
