// Connected components of a UDC surface and of a triangle mesh, with their areas: the measure of a
// sample's cleanliness (how much of its surface is small floating pieces) and the post-processing
// step that removes those pieces.
//
// On a grid, a quad (flagged inner edge, udc/udc_grid.h) touches the 4 cubes around its edge; two quads
// are connected when they share a cube, i.e. a vertex of the extracted mesh. Its area is that of the
// two triangles of udc/extract.h's fixed split, in grid units^2. On a mesh, two triangles are
// connected when they share a vertex index.
#pragma once
#include <cstdint>
#include <vector>

#include "mesh.h"
#include "udc_grid.h"

namespace genudc {

struct Components {
  std::vector<double> area;  // per component
  double total() const;
  double largest() const;
  // Share of the total area in components smaller than `relative` x the largest (0 without faces).
  double small_area_fraction(double relative) const;
};

// label[e] for every entry e of grid.F (3 X^3): the component of that quad, -1 where no quad.
Components grid_components(const UdcGrid& grid, std::vector<int32_t>* label = nullptr);
Components mesh_components(const TriMesh& mesh);

// Unflags every quad of a component whose area is below `relative` x the largest; returns how many
// quads it removed. relative = 0.05 drops the pieces that cleanliness counts as small.
int64_t remove_small_components(UdcGrid& grid, double relative);

}  // namespace genudc
