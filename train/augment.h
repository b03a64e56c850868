// Data augmentation by the 48 symmetries of the cube (6 axis permutations x 8 flips) on UDC grids.
//
// F and V in the layout of udc/udc_grid.h (F[c, i, j, k]: the edge leaving node (i, j, k) along c;
// V[c, i, j, k]: coordinate c of cube (i, j, k)'s vertex relative to the cube).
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
#include <string>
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

// Which symmetries training may draw (data.augment in the run config). Aligned categories (ShapeNet-
// style data, synthetic furniture) have an up axis that augmentation must keep, or the model learns
// chairs lying on their side:
//   none          the identity only;
//   mirror        the identity and the left-right mirror (flip of the mirror axis, a horizontal axis):
//                 a true symmetry of most furniture; mirrors along the front-back axis would make
//                 chairs face backwards, which aligned data never shows;
//   up-rotations  the 8 symmetries that map the up axis to itself, upright (the 4 quarter turns about
//                 the up axis and their mirror images);
//   all           all 48 (for data without a preferred orientation).
enum class AugmentMode { none, mirror, up_rotations, all };
AugmentMode parse_augment_mode(const std::string& name);  // throws std::invalid_argument naming the choices
std::string augment_mode_name(AugmentMode m);
// The symmetry indices a mode allows, ascending (so index 0, the identity, comes first); up_axis and
// mirror_axis in 0..2 and different.
std::vector<int> allowed_symmetries(AugmentMode m, int up_axis, int mirror_axis = 0);

// Where a point of [0, X]^3 (grid units) goes.
std::array<double, 3> map_point(const GridSymmetry& s, int X, const std::array<double, 3>& p);

// F_out, V_out = the symmetric image of (F_in, V_in); each array is 3 * X^3 (outputs must not alias inputs).
void apply_symmetry(const GridSymmetry& s, int X, const uint8_t* F_in, const float* V_in, uint8_t* F_out,
                    float* V_out);
void apply_symmetry(const GridSymmetry& s, int X, const std::vector<uint8_t>& F_in, const std::vector<float>& V_in,
                    std::vector<uint8_t>& F_out, std::vector<float>& V_out);

}  // namespace genudc
