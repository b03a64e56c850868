// Box-shaped UDC grids made directly (no mesh, no fitting): training data for tests and benchmarks.
#pragma once
#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "train/dataset.h"

namespace genudc {

// The closed surface around the cubes [lo, hi) (per axis, 0 <= lo < hi <= X - 1): every inner grid edge
// whose two nodes lie on different sides of it is flagged; every vertex is at its cube's centre (0.5).
UdcGrid box_grid(int X, const std::array<int, 3>& lo, const std::array<int, 3>& hi, const std::string& name);

// `count` boxes of seeded random sizes and positions inside [1, X - 2].
std::vector<UdcGrid> random_box_grids(int X, int count, uint64_t seed);

}  // namespace genudc
