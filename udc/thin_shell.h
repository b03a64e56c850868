// Thin shells for the fit (FitOptions::thin_shell_cells / thick_shell_cells): two parallel sheets
// closer than a cell (a chair's backrest, a thin table top) cross a grid line either within one edge
// (one flag, one sheet on the mid-surface) or on two neighbouring edges (two flags, two sheets on the
// sides), alternating wherever the mid-surface passes a node plane: the staircase of docs/udc.md.
// Deciding per line (replacing a close pair of crossings by one) opens holes, because neighbouring
// lines disagree. Here the decision is made on the mesh instead, so every line sees the same surface:
//   1. while the fit computes the crossings, every pair of crossings on one lattice line from two
//      faces with parallel normals (|n_f . n_g| >= 0.9, both at least 0.3 along the line, so a line
//      grazing a curved surface near its silhouette does not count) whose distance along the normal
//      h = dt (|n_f,a| + |n_g,a|) / 2 is in [0.01, threshold] cells is a vote: mid-point, normal, h;
//   2. each vote counts for the cubes within half a cell of its mid-point; a cube whose votes
//      disagree (normals not parallel, or mid-points more than 0.15 cell apart along the normal:
//      three sheets, two shells meeting at an angle) moves nothing;
//   3. every mesh vertex within h/2 (+ 0.1 cell, tapered to nothing at + 0.3 cell) of the mid-plane
//      of its cube's votes is moved: onto the mid-plane along the mean normal (collapse; fully for
//      h <= 3/4 of thin_shell_cells, tapered to no move at it), or, for h between thin_shell_cells and
//      thick_shell_cells, away from it until the sheets are thick_shell_cells apart (then every line
//      crosses them on two edges). The move is a function of the position only, so vertices at one
//      position (unwelded seams, the rim strip joining the two sheets) move together and the mesh
//      stays as closed as it was. The fit then takes the crossings of the faces with a moved vertex
//      back out and computes them again where the faces now are.
// A collapse costs h / 2 of distance to the input's sides, an inflation (thick - h) / 2, for a surface
// without terraces.
#pragma once
#include <cstdint>
#include <vector>

#include "mesh.h"

namespace genudc {

class ThinShellDetector {
 public:
  struct Crossing {
    double t;            // position along the line (cells)
    int32_t face, prev;  // prev: the previous crossing on the same line (-1: none)
    uint32_t edge;       // flat index of the crossed edge in F
  };
  // A fit at resolution X of a mesh with n_faces faces: shells thinner than `collapse` cells go onto
  // their mid-surface, those between it and `inflate` (0 = none) are pushed apart to `inflate` cells.
  void begin(int X, size_t n_faces, double collapse, double inflate);
  // The unit normal (grid units) of face f; call before its crossings.
  void set_face_normal(size_t f, const double n[3]);
  // A crossing of face f with the lattice line of axis a through (u, w) = (ju, jw) at position t
  // (cells), on the edge with flat index `edge`.
  void add_crossing(int a, int64_t ju, int64_t jw, double t, size_t f, size_t edge);
  // The crossings of face f, in the order they were added.
  const Crossing* face_begin(size_t f) const { return crossings_.data() + face_range_[2 * f]; }
  const Crossing* face_end(size_t f) const { return crossings_.data() + face_range_[2 * f + 1]; }
  int64_t votes() const { return votes_; }
  // Moves the positions g (grid units, one per mesh vertex; only those with used[v] != 0) onto the
  // mid-surfaces the votes found; moved[v] = 1 for the vertices moved. Returns their number.
  int64_t move_to_mid_surface(std::vector<Vec3d>& g, const std::vector<uint8_t>& used, std::vector<uint8_t>& moved);

 private:
  struct Vote {
    double m[3], n[3], h;
  };
  struct CubeVotes {
    double n_ref[3];          // the first vote's normal: the others are flipped to agree with it
    double n[3], m[3], h, d, dd;  // sums of normals, mid-points, thickness, offset n_ref . m and its square
    int count;
    bool conflict;
  };
  void add_vote(const Vote& v);
  void splat(const Vote& v, size_t cube);

  int X_ = 0;
  double collapse_ = 0, inflate_ = 0, tau_ = 0;  // tau_: the larger, up to which pairs vote
  std::vector<float> normals_;  // (faces, 3)
  std::vector<int32_t> line_head_;  // (3, X, X): last crossing on each lattice line, -1 none
  std::vector<Crossing> crossings_;
  std::vector<int32_t> face_range_;  // (faces, 2): [begin, end) of each face's crossings
  int64_t votes_ = 0;
  std::vector<int32_t> cube_slot_;  // (X, X, X): 1 + index into cubes_, 0 none (reset sparsely)
  std::vector<CubeVotes> cubes_;
  std::vector<int32_t> cube_of_;
};

}  // namespace genudc
