// A z-buffer triangle rasteriser on the CPU: depth + face id per pixel, orthographic or perspective
// camera. Used for the LFD silhouettes (eval/lfd.h) and the shaded previews (udc/render.h).
//
// Conventions: pixel (x, y) has its centre at (x + 0.5, y + 0.5), y grows downwards, a pixel is
// covered when its centre is inside the triangle or on a top-left edge (so two triangles sharing an
// edge never both cover a pixel, and no pixel between them is missed). Triangles are two-sided.
// Perspective: triangles with a vertex closer than `near` are skipped (no clipping; the fixed preview
// and LFD cameras never come that close).
#pragma once
#include <cstdint>
#include <vector>

#include "mesh.h"

namespace genudc {

struct Camera {
  Vec3d eye{0, 0, 3}, target{0, 0, 0}, up{0, 1, 0};
  bool perspective = false;
  double fov_y_deg = 40;    // perspective: vertical field of view
  double half_height = 1;   // orthographic: half the visible height, in world units
  double near = 1e-3;       // perspective: minimum depth
};

struct RasterImage {
  int width = 0, height = 0;
  std::vector<float> depth;    // (height, width): depth along the view axis; +inf = background
  std::vector<int32_t> face;   // (height, width): index of the visible triangle; -1 = background
};

// Depth-tested rasterisation of every triangle of `mesh`. Ties in depth keep the lower face index.
RasterImage rasterize(const TriMesh& mesh, const Camera& cam, int width, int height);

// Coverage only (no depth test): mask (height, width) gets 1 where any triangle covers the pixel
// centre, else 0. The LFD silhouette renderer.
void rasterize_silhouette(const TriMesh& mesh, const Camera& cam, int width, int height, std::vector<uint8_t>& mask);

// The camera frame: right, up, forward unit vectors (forward = towards the target).
void camera_frame(const Camera& cam, Vec3d& right, Vec3d& up, Vec3d& forward);

}  // namespace genudc
