// Shaded previews of meshes: one fixed camera (3/4 view from the front-right, above, y up), the mesh
// centred and scaled into the unit sphere, two-sided Lambert lighting (UDC meshes may be unoriented,
// so |n . l| is used), 2x2 supersampling. A grid renders several meshes into one image.
#pragma once
#include <cstdint>
#include <string>
#include <vector>

#include "image.h"
#include "mesh.h"

namespace genudc {

// One mesh in a px x px image (white background; an empty mesh gives a blank image).
RgbImage render_mesh(const TriMesh& mesh, int px);

// meshes laid out row by row in a cols x rows grid of cell_px cells (rows = 0: as many as needed).
// Throws std::invalid_argument if the meshes do not fit in cols x rows.
RgbImage render_grid_image(const std::vector<TriMesh>& meshes, int cols, int rows, int cell_px);

// render_grid_image + atomic PNG write: the API the demo uses.
void render_grid(const std::vector<TriMesh>& meshes, int cols, int cell_px, const std::string& png_path);

}  // namespace genudc
