#include "augment.h"

#include <stdexcept>
#include <string>

namespace genudc {

GridSymmetry grid_symmetry(int index) {
  if (index < 0 || index >= kNumGridSymmetries)
    throw std::invalid_argument("grid symmetry index " + std::to_string(index) + " outside [0, 48)");
  static const int perms[6][3] = {{0, 1, 2}, {0, 2, 1}, {1, 0, 2}, {1, 2, 0}, {2, 0, 1}, {2, 1, 0}};
  GridSymmetry s;
  for (int a = 0; a < 3; ++a) {
    s.perm[a] = perms[index / 8][a];
    s.flip[a] = (index >> a) & 1;
  }
  return s;
}

AugmentMode parse_augment_mode(const std::string& name) {
  if (name == "none") return AugmentMode::none;
  if (name == "mirror") return AugmentMode::mirror;
  if (name == "up-rotations") return AugmentMode::up_rotations;
  if (name == "all") return AugmentMode::all;
  throw std::invalid_argument("unknown augmentation '" + name + "' (known: none, mirror, up-rotations, all)");
}

std::string augment_mode_name(AugmentMode m) {
  switch (m) {
    case AugmentMode::none: return "none";
    case AugmentMode::mirror: return "mirror";
    case AugmentMode::up_rotations: return "up-rotations";
    case AugmentMode::all: return "all";
  }
  return "?";
}

std::vector<int> allowed_symmetries(AugmentMode m, int up_axis, int mirror_axis) {
  if (up_axis < 0 || up_axis > 2 || mirror_axis < 0 || mirror_axis > 2 || up_axis == mirror_axis)
    throw std::invalid_argument("up and mirror axes must be two different axes of 0, 1, 2");
  std::vector<int> out;
  for (int i = 0; i < kNumGridSymmetries; ++i) {
    const GridSymmetry s = grid_symmetry(i);
    const bool keeps_up = s.perm[up_axis] == up_axis && !s.flip[up_axis];  // new up axis = old, not flipped
    const int flips = int(s.flip[0]) + int(s.flip[1]) + int(s.flip[2]);
    const bool unpermuted = s.perm == std::array<int, 3>{0, 1, 2};
    bool ok = false;
    switch (m) {
      case AugmentMode::none: ok = i == 0; break;
      case AugmentMode::mirror: ok = unpermuted && (flips == 0 || (flips == 1 && s.flip[mirror_axis])); break;
      case AugmentMode::up_rotations: ok = keeps_up; break;
      case AugmentMode::all: ok = true; break;
    }
    if (ok) out.push_back(i);
  }
  return out;
}

std::array<double, 3> map_point(const GridSymmetry& s, int X, const std::array<double, 3>& p) {
  std::array<double, 3> q{};
  for (int a = 0; a < 3; ++a) q[a] = s.flip[a] ? X - p[s.perm[a]] : p[s.perm[a]];
  return q;
}

void apply_symmetry(const GridSymmetry& s, int X, const uint8_t* F_in, const float* V_in, uint8_t* F_out,
                    float* V_out) {
  const int64_t n = int64_t(X), n3 = n * n * n;
  auto at = [n](const int64_t p[3]) { return (p[0] * n + p[1]) * n + p[2]; };
#pragma omp parallel for schedule(static)
  for (int64_t i = 0; i < n; ++i)
    for (int64_t j = 0; j < n; ++j)
      for (int64_t k = 0; k < n; ++k) {
        const int64_t q[3] = {i, j, k}, out = at(q);
        int64_t cube[3], node[3];  // old cube index; old node index (edges across their own axis)
        for (int a = 0; a < 3; ++a) {
          cube[s.perm[a]] = s.flip[a] ? n - 1 - q[a] : q[a];
          node[s.perm[a]] = s.flip[a] ? n - q[a] : q[a];
        }
        for (int a = 0; a < 3; ++a) {
          const int c = s.perm[a];
          const float v = V_in[c * n3 + at(cube)];
          V_out[a * n3 + out] = s.flip[a] ? 1.0f - v : v;
          int64_t p[3] = {node[0], node[1], node[2]};
          p[c] = cube[c];  // the edge's own axis: start node X - 1 - q when flipped
          const bool stored = p[0] < n && p[1] < n && p[2] < n;
          F_out[a * n3 + out] = stored ? F_in[c * n3 + at(p)] : 0;
        }
      }
}

void apply_symmetry(const GridSymmetry& s, int X, const std::vector<uint8_t>& F_in, const std::vector<float>& V_in,
                    std::vector<uint8_t>& F_out, std::vector<float>& V_out) {
  const size_t size = size_t(3) * size_t(X) * size_t(X) * size_t(X);
  if (F_in.size() != size || V_in.size() != size)
    throw std::invalid_argument("apply_symmetry: F and V must hold 3 * X^3 = " + std::to_string(size) + " values");
  F_out.resize(size);
  V_out.resize(size);
  apply_symmetry(s, X, F_in.data(), V_in.data(), F_out.data(), V_out.data());
}

}  // namespace genudc
