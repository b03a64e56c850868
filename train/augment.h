// Data augmentation by the 48 symmetries of the cube (6 axis permutations x 8 flips) on UDC grids.
//
// Layout (udc/udc_file.h): F (3, X, X, X) uint8, F[c, i, j, k] = the grid edge leaving node (i, j, k)
// along axis c (nodes 0..X, entries that are not inner edges are 0); V (3, X, X, X) float in [0, 1],
// V[c, i, j, k] = coordinate c of cube (i, j, k)'s vertex relative to the cube.
//
// A symmetry maps a point p of the grid box [0, X]^3 (grid units) to q with
//   q[a] = flip[a] ? X - p[perm[a]] : p[perm[a]]      (new axis a is old axis perm[a]).
// Consequences for the arrays:
// - cube index (X cubes): q[a] = flip[a] ? X - 1 - p[perm[a]] : p[perm[a]]; V channel a comes from old
//   channel perm[a], mirrored v -> 1 - v when flip[a];
// - node index (X + 1 nodes): q[b] = flip[b] ? X - p[perm[b]] : p[perm[b]], BUT the edge along its own
//   axis a starts at the other end once flipped, so its start node moves by one: X - 1 - p[perm[a]].
//   F channel a comes from old channel perm[a]. Old positions outside the stored X^3 are padding (0).
#pragma once
#include <array>
#include <cstdint>
#include <vector>

namespace genudc {

struct GridSymmetry {
  std::array<int, 3> perm{0, 1, 2};          // new axis a = old axis perm[a]
  std::array<bool, 3> flip{false, false, false};  // mirrored along new axis a
  bool is_identity() const { return perm == std::array<int, 3>{0, 1, 2} && !flip[0] && !flip[1] && !flip[2]; }
};

constexpr int kNumGridSymmetries = 48;
// Symmetry `index` in [0, 48): index / 8 picks the permutation (0 = identity), index % 8 the flip bits.
GridSymmetry grid_symmetry(int index);

// Where a point of [0, X]^3 (grid units) goes.
std::array<double, 3> map_point(const GridSymmetry& s, int X, const std::array<double, 3>& p);

// F_out, V_out = the symmetric image of (F_in, V_in); each array is 3 * X^3 (outputs must not alias inputs).
void apply_symmetry(const GridSymmetry& s, int X, const uint8_t* F_in, const float* V_in, uint8_t* F_out,
                    float* V_out);
void apply_symmetry(const GridSymmetry& s, int X, const std::vector<uint8_t>& F_in, const std::vector<float>& V_in,
                    std::vector<uint8_t>& F_out, std::vector<float>& V_out);

}  // namespace genudc
