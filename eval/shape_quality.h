// Sample quality beyond set distances (`genudc eval --metrics ...,clean,upright`):
//
//   clean    per generated mesh, the share of its surface area in pieces smaller than 5 % of its
//            largest piece (udc/components.h: triangles sharing a vertex are one piece); the set's
//            median and mean, and the share of shapes at most 1 %. Needs meshes.
//   upright  per generated shape, the proper axis rotation (one of 24: the up direction to any of
//            the 6 axis directions, times 4 turns about it) that brings it closest (Chamfer on a
//            512-point subsample of the normalised cloud) to its nearest reference shape. The shape
//            is upright when that rotation keeps its up axis pointing up: the set's fraction.
#pragma once
#include <vector>

#include "pointcloud.h"

namespace genudc {

constexpr double kSmallPieceRelative = 0.05;  // "small": below 5 % of the largest piece's area

struct Cleanliness {
  std::vector<double> small_area_fraction;  // per mesh
  double median = 0, mean = 0, share_at_most_1pct = 0;
};
Cleanliness cleanliness(const std::vector<TriMesh>& meshes);

// up_of[i]: the direction index (0..5: +x, -x, +y, -y, +z, -z) the best rotation maps to +up_axis,
// i.e. where shape i's own "up" points. Returns the fraction with up_of[i] == +up_axis.
double upright_fraction(const std::vector<PointCloud>& gen, const std::vector<PointCloud>& ref, int up_axis,
                        std::vector<int>* up_of = nullptr);

}  // namespace genudc
