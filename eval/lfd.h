// Light field distance (Chen et al. 2003), our own implementation.
//
// A shape is moved so that its area-weighted surface centroid is at the origin and scaled so that
// its farthest vertex is at distance 1, then seen by orthographic cameras from the 20 vertices of a
// dodecahedron; opposite vertices give mirror-image silhouettes with identical features, so 10 views
// per dodecahedron are kept. 10 dodecahedra (light fields), rotated by fixed rotations, give 100
// silhouettes per shape (image_px^2, our rasteriser). Each view is described by
//   35 ART coefficients |F_nm| / |F_00| (n < 3 radial, m < 12 angular, (n, m) != (0, 0)) on a
//   101 x 101 grid over the image's inscribed disc, 10 Fourier coefficients |F_k| / |F_0| of the
//   centroid distance along the outer contour of the largest connected region, eccentricity
//   (lambda_min / lambda_max of the second moments) and circularity 4 pi A / P^2,
// each quantised to 8 bits. The view cost is  sum|dART| + 2 sum|dFD| + 2|dCIR| + |dECC|  (the
// original's weights, L1 on our linear quantisation). Shape distance:
//   LFD(A, B) = min over light fields i of A, j of B and the 60 rotations r of the dodecahedron of
//               sum over the 10 views v of cost(A_i[v], B_j[r(v)]).
// docs/eval.md lists where this differs from the original 3DAlignment executable.
#pragma once
#include <array>
#include <cstdint>
#include <vector>

#include "udc/mesh.h"

namespace genudc {

class Progress;

constexpr int kLfdLightFields = 10, kLfdViews = 10, kLfdArt = 35, kLfdFourier = 10;
constexpr int kLfdFeatures = 48;  // 35 + 10 + 1 + 1, padded to 48

struct LfdOptions {
  int image_px = 256;
};

// One view's features before quantisation.
struct ViewFeatures {
  std::array<float, kLfdArt> art{};
  std::array<float, kLfdFourier> fourier{};
  float eccentricity = 0, circularity = 0;
};

// Features of a silhouette mask (px x px, 1 = covered). An empty mask gives all zeros.
ViewFeatures silhouette_features(const std::vector<uint8_t>& mask, int px);

// Quantised, weighted features of every view: q[(lf * 10 + view) * 48 + k].
struct LfdDescriptor {
  std::vector<int16_t> q;
};

LfdDescriptor lfd_descriptor(const TriMesh& mesh, const LfdOptions& opt = {});
double lfd_distance(const LfdDescriptor& a, const LfdDescriptor& b);

// Descriptors of many meshes in parallel (static schedule), then matrices with lfd_matrix.
std::vector<LfdDescriptor> lfd_descriptors(const std::vector<TriMesh>& meshes, const LfdOptions& opt = {},
                                           Progress* progress = nullptr);
std::vector<double> lfd_matrix(const std::vector<LfdDescriptor>& a, const std::vector<LfdDescriptor>& b, bool same_set,
                               Progress* progress = nullptr);

// Geometry, exposed for tests: the 10 view directions of light field `lf` (unit vectors), the 60
// rotations of the dodecahedron as view permutations (rotation r maps base view v to view perm[r][v]),
// and the rotation matrix of light field `lf` (row-major 3x3).
std::vector<Vec3d> lfd_view_directions(int lf);
const std::vector<std::array<int, kLfdViews>>& lfd_rotation_permutations();
std::array<double, 9> lfd_light_field_rotation(int lf);
const std::vector<std::array<double, 9>>& lfd_dodecahedron_rotations();  // the 60 rotation matrices

}  // namespace genudc
