// Jensen-Shannon divergence between two sets of point clouds (latent_3d_points / PointFlow):
// every point of every cloud goes to its nearest point of the 28^3 grid {i/27 - 0.5} restricted to
// the ball |g| <= 0.5 (points outside the ball snap onto its outer shell); the total counts over the
// whole set, normalised, give P (generated) and Q (reference);
// JSD = H((P + Q) / 2) - (H(P) + H(Q)) / 2 in bits (base 2), in [0, 1].
#pragma once
#include <cstdint>
#include <vector>

#include "pointcloud.h"

namespace genudc {

constexpr int kJsdResolution = 28;

// Counts per kept grid point (the kept points in i, j, k order, k fastest).
std::vector<int64_t> jsd_grid_counts(const std::vector<PointCloud>& set);
int jsd_grid_size();  // number of grid points inside the ball

double jsd_from_counts(const std::vector<int64_t>& p, const std::vector<int64_t>& q);
double jsd_between_sets(const std::vector<PointCloud>& gen, const std::vector<PointCloud>& ref);

}  // namespace genudc
