#include "synth.h"

#include <cmath>
#include <stdexcept>

namespace genudc {

namespace {

constexpr double kPi = 3.14159265358979323846;

// Uniform double in [lo, hi).
double U(Rng& rng, double lo, double hi) { return lo + (hi - lo) * rng.uniform_double(); }
bool chance(Rng& rng, double p) { return rng.uniform_double() < p; }
int pick(Rng& rng, int lo, int hi) { return lo + int(rng.below(uint64_t(hi - lo + 1))); }  // [lo, hi]

// A vertical leg standing on the floor, centred at (x, z): a square post or a round one.
void add_leg(TriMesh& m, double x, double z, double height, double thick, bool round) {
  if (round)
    add_cylinder(m, {x, 0.0, z}, 1, height, thick / 2, 12);
  else
    add_box(m, {x - thick / 2, 0.0, z - thick / 2}, {x + thick / 2, height, z + thick / 2});
}

// A horizontal bar of square section `thick` between two points that share y and either x or z.
void add_bar(TriMesh& m, const Vec3d& a, const Vec3d& b, double thick) {
  Vec3d lo, hi;
  for (int i = 0; i < 3; ++i) {
    lo[i] = std::min(a[i], b[i]) - thick / 2;
    hi[i] = std::max(a[i], b[i]) + thick / 2;
  }
  add_box(m, lo, hi);
}

// Four legs at the corners of a w x d rectangle inset by `inset`, optional stretchers between them.
void add_four_legs(TriMesh& m, Rng& rng, double w, double d, double height, double inset) {
  const double thick = U(rng, 0.03, 0.06);
  const bool round = chance(rng, 0.4);
  const double x = w / 2 - inset, z = d / 2 - inset;
  for (double sx : {-1.0, 1.0})
    for (double sz : {-1.0, 1.0}) add_leg(m, sx * x, sz * z, height, thick, round);
  const int stretchers = pick(rng, 0, 2);  // 0: none, 1: H-shape, 2: box
  const double y = U(rng, 0.1, 0.25) * height;
  const double bt = thick * 0.6;
  if (stretchers >= 1) {
    add_bar(m, {-x, y, -z}, {-x, y, z}, bt);
    add_bar(m, {x, y, -z}, {x, y, z}, bt);
  }
  if (stretchers == 1) add_bar(m, {-x, y, 0.0}, {x, y, 0.0}, bt);
  if (stretchers == 2) {
    add_bar(m, {-x, y, -z}, {x, y, -z}, bt);
    add_bar(m, {-x, y, z}, {x, y, z}, bt);
  }
}

// Backrest rising from y0 at the back edge (z = -d/2): a solid slab, vertical slats or horizontal rails
// between two posts.
void add_back(TriMesh& m, Rng& rng, double w, double d, double y0, double height) {
  const double t = U(rng, 0.025, 0.05);
  const double z0 = -d / 2, z1 = -d / 2 + t;
  const int style = pick(rng, 0, 2);
  if (style == 0) {
    add_box(m, {-w / 2, y0, z0}, {w / 2, y0 + height, z1});
    return;
  }
  const double post = U(rng, 0.03, 0.05);
  add_box(m, {-w / 2, y0, z0}, {-w / 2 + post, y0 + height, z1});
  add_box(m, {w / 2 - post, y0, z0}, {w / 2, y0 + height, z1});
  const double rail = U(rng, 0.04, 0.1);
  add_box(m, {-w / 2, y0 + height - rail, z0}, {w / 2, y0 + height, z1});  // top rail
  if (style == 1) {
    const int slats = pick(rng, 2, 5);
    const double sw = U(rng, 0.02, 0.05);
    for (int i = 1; i <= slats; ++i) {
      const double x = -w / 2 + w * i / (slats + 1);
      add_box(m, {x - sw / 2, y0, z0 + t * 0.2}, {x + sw / 2, y0 + height - rail, z1 - t * 0.2});
    }
  } else {
    const int rails = pick(rng, 1, 3);
    for (int i = 1; i <= rails; ++i) {
      const double y = y0 + (height - rail) * i / (rails + 1);
      add_box(m, {-w / 2, y - rail / 3, z0 + t * 0.2}, {w / 2, y + rail / 3, z1 - t * 0.2});
    }
  }
}

// Two arm rests (horizontal bars on front supports) beside a seat of w x d at seat height y0.
void add_arms(TriMesh& m, Rng& rng, double w, double d, double y0) {
  const double h = U(rng, 0.18, 0.28), t = U(rng, 0.03, 0.06);
  for (double s : {-1.0, 1.0}) {
    const double x = s * (w / 2 - t / 2);
    add_box(m, {x - t / 2, y0 + h - t, -d / 2}, {x + t / 2, y0 + h, d / 2});      // rest
    add_box(m, {x - t / 2, y0, d / 2 - 2 * t}, {x + t / 2, y0 + h, d / 2 - t});  // front support
  }
}

TriMesh make_chair(Rng& rng) {
  TriMesh m;
  const double w = U(rng, 0.4, 0.6), d = U(rng, 0.4, 0.55), h = U(rng, 0.4, 0.5), t = U(rng, 0.03, 0.08);
  add_box(m, {-w / 2, h - t, -d / 2}, {w / 2, h, d / 2});  // seat
  add_four_legs(m, rng, w, d, h - t, U(rng, 0.0, 0.05));
  add_back(m, rng, w, d, h, U(rng, 0.3, 0.6));
  if (chance(rng, 0.35)) add_arms(m, rng, w, d, h);
  return m;
}

TriMesh make_table(Rng& rng) {
  TriMesh m;
  const double h = U(rng, 0.65, 0.8), t = U(rng, 0.03, 0.06);
  if (chance(rng, 0.3)) {  // round top on a pedestal or three legs
    const double r = U(rng, 0.35, 0.65);
    add_cylinder(m, {0.0, h - t, 0.0}, 1, t, r, 32);
    if (chance(rng, 0.6)) {
      add_cylinder(m, {0.0, 0.0, 0.0}, 1, h - t, U(rng, 0.04, 0.09), 16);  // column
      const double foot = U(rng, 0.5, 0.8) * r;
      if (chance(rng, 0.5))
        add_cylinder(m, {0.0, 0.0, 0.0}, 1, U(rng, 0.02, 0.05), foot, 24);  // disc foot
      else {
        const double ft = U(rng, 0.04, 0.07);
        add_box(m, {-foot, 0.0, -ft / 2}, {foot, ft, ft / 2});  // cross foot
        add_box(m, {-ft / 2, 0.0, -foot}, {ft / 2, ft, foot});
      }
    } else {
      const int legs = pick(rng, 3, 4);
      const double lr = r * U(rng, 0.55, 0.8), thick = U(rng, 0.03, 0.06);
      for (int i = 0; i < legs; ++i) {
        const double a = 2 * kPi * i / legs;
        add_leg(m, lr * std::cos(a), lr * std::sin(a), h - t, thick, true);
      }
    }
    return m;
  }
  const double w = U(rng, 0.8, 1.8), d = U(rng, 0.5, 1.0);
  add_box(m, {-w / 2, h - t, -d / 2}, {w / 2, h, d / 2});
  const double inset = U(rng, 0.02, 0.12);
  add_four_legs(m, rng, w, d, h - t, inset);
  if (chance(rng, 0.6)) {  // apron under the top
    const double ah = U(rng, 0.06, 0.12), at = 0.02, x = w / 2 - inset, z = d / 2 - inset;
    add_box(m, {-x, h - t - ah, -z - at / 2}, {x, h - t, -z + at / 2});
    add_box(m, {-x, h - t - ah, z - at / 2}, {x, h - t, z + at / 2});
    add_box(m, {-x - at / 2, h - t - ah, -z}, {-x + at / 2, h - t, z});
    add_box(m, {x - at / 2, h - t - ah, -z}, {x + at / 2, h - t, z});
  }
  if (chance(rng, 0.25)) {  // lower shelf
    const double y = U(rng, 0.12, 0.25), x = w / 2 - inset, z = d / 2 - inset;
    add_box(m, {-x, y, -z}, {x, y + 0.02, z});
  }
  return m;
}

TriMesh make_stool(Rng& rng) {
  TriMesh m;
  const double h = U(rng, 0.45, 0.8), t = U(rng, 0.03, 0.06);
  const bool round_seat = chance(rng, 0.6);
  const double r = U(rng, 0.15, 0.22);
  if (round_seat)
    add_cylinder(m, {0.0, h - t, 0.0}, 1, t, r, 24);
  else
    add_box(m, {-r, h - t, -r}, {r, h, r});
  const int legs = pick(rng, 3, 4);
  const double lr = r * U(rng, 0.6, 0.85), thick = U(rng, 0.025, 0.045);
  const bool rings = chance(rng, 0.6);
  const double ry = U(rng, 0.25, 0.45) * h;
  std::vector<Vec3d> feet;
  for (int i = 0; i < legs; ++i) {
    const double a = 2 * kPi * (i + 0.5) / legs;
    feet.push_back({lr * std::cos(a), ry, lr * std::sin(a)});
    add_leg(m, feet.back()[0], feet.back()[2], h - t, thick, chance(rng, 0.5));
  }
  if (rings && legs == 4) {  // stretchers between adjacent legs (axis-aligned for 4 legs)
    for (int i = 0; i < legs; ++i) {
      Vec3d a = feet[i], b = feet[(i + 1) % legs];
      if (std::abs(a[0] - b[0]) < 1e-9 || std::abs(a[2] - b[2]) < 1e-9) add_bar(m, a, b, thick * 0.6);
    }
  }
  return m;
}

TriMesh make_bench(Rng& rng) {
  TriMesh m;
  const double w = U(rng, 1.0, 1.8), d = U(rng, 0.3, 0.45), h = U(rng, 0.4, 0.48), t = U(rng, 0.03, 0.07);
  add_box(m, {-w / 2, h - t, -d / 2}, {w / 2, h, d / 2});
  if (chance(rng, 0.4)) {  // two panel ends
    const double pt = U(rng, 0.03, 0.06), inset = U(rng, 0.0, 0.15);
    for (double s : {-1.0, 1.0}) {
      const double x = s * (w / 2 - inset);
      add_box(m, {x - pt / 2, 0.0, -d / 2}, {x + pt / 2, h - t, d / 2});
    }
  } else {
    add_four_legs(m, rng, w, d, h - t, U(rng, 0.02, 0.1));
    if (chance(rng, 0.5)) {  // middle pair for long benches
      const double thick = 0.04;
      add_leg(m, 0.0, -d / 2 + 0.05, h - t, thick, false);
      add_leg(m, 0.0, d / 2 - 0.05, h - t, thick, false);
    }
  }
  if (chance(rng, 0.4)) add_back(m, rng, w, d, h, U(rng, 0.25, 0.45));
  return m;
}

TriMesh make_shelf(Rng& rng) {
  TriMesh m;
  const double w = U(rng, 0.5, 1.2), d = U(rng, 0.25, 0.45), h = U(rng, 0.6, 2.0), t = U(rng, 0.015, 0.04);
  for (double s : {-1.0, 1.0}) {  // side panels
    const double x = s * (w / 2 - t / 2);
    add_box(m, {x - t / 2, 0.0, -d / 2}, {x + t / 2, h, d / 2});
  }
  const int shelves = pick(rng, 2, 5);
  const double base = U(rng, 0.0, 0.1);
  for (int i = 0; i < shelves; ++i) {
    const double y = base + (h - base - t) * i / (shelves - 1);
    add_box(m, {-w / 2 + t, y, -d / 2}, {w / 2 - t, y + t, d / 2});
  }
  if (chance(rng, 0.5)) add_box(m, {-w / 2, 0.0, -d / 2}, {w / 2, h, -d / 2 + t * 0.5});  // back panel
  return m;
}

}  // namespace

void add_box(TriMesh& m, const Vec3d& lo, const Vec3d& hi) {
  const int32_t b = int32_t(m.vertices.size());
  for (int i = 0; i < 8; ++i)  // corner i: bit 0 -> x, bit 1 -> y, bit 2 -> z
    m.vertices.push_back({(i & 1) ? hi[0] : lo[0], (i & 2) ? hi[1] : lo[1], (i & 4) ? hi[2] : lo[2]});
  // Each face as a quad (a, b, c, d) counter-clockwise seen from outside.
  const int quads[6][4] = {{0, 4, 6, 2}, {1, 3, 7, 5}, {0, 1, 5, 4}, {2, 6, 7, 3}, {0, 2, 3, 1}, {4, 5, 7, 6}};
  for (const auto& q : quads) {
    m.faces.push_back({b + q[0], b + q[1], b + q[2]});
    m.faces.push_back({b + q[0], b + q[2], b + q[3]});
  }
}

void add_cylinder(TriMesh& m, const Vec3d& base, int axis, double length, double radius, int segments) {
  if (segments < 3 || axis < 0 || axis > 2) throw std::invalid_argument("add_cylinder: segments >= 3, axis 0..2");
  // Local frame: u, v span the cross-section, w = axis, with (u, v, w) right-handed.
  const int u = (axis + 1) % 3, v = (axis + 2) % 3;
  const int32_t b = int32_t(m.vertices.size());
  for (int cap = 0; cap < 2; ++cap)
    for (int s = 0; s < segments; ++s) {
      const double a = 2 * kPi * s / segments;
      Vec3d p = base;
      p[u] += radius * std::cos(a);
      p[v] += radius * std::sin(a);
      p[axis] += cap * length;
      m.vertices.push_back(p);
    }
  Vec3d c0 = base, c1 = base;
  c1[axis] += length;
  const int32_t i0 = int32_t(m.vertices.size()), i1 = i0 + 1;
  m.vertices.push_back(c0);
  m.vertices.push_back(c1);
  for (int s = 0; s < segments; ++s) {
    const int32_t a0 = b + s, a1 = b + (s + 1) % segments;  // bottom ring
    const int32_t t0 = a0 + segments, t1 = a1 + segments;   // top ring
    m.faces.push_back({a0, a1, t1});
    m.faces.push_back({a0, t1, t0});
    m.faces.push_back({i0, a1, a0});  // bottom cap faces -axis
    m.faces.push_back({i1, t0, t1});  // top cap faces +axis
  }
}

const std::vector<std::string>& synth_categories() {
  static const std::vector<std::string> names{"chair", "table", "stool", "bench", "shelf"};
  return names;
}

TriMesh synth_shape(const std::string& category, Rng& rng) {
  if (category == "chair") return make_chair(rng);
  if (category == "table") return make_table(rng);
  if (category == "stool") return make_stool(rng);
  if (category == "bench") return make_bench(rng);
  if (category == "shelf") return make_shelf(rng);
  std::string known;
  for (const auto& c : synth_categories()) known += (known.empty() ? "" : "|") + c;
  throw std::invalid_argument("unknown category '" + category + "' (known: " + known + ")");
}

TriMesh synth_shape_indexed(const std::string& category, uint64_t seed, int64_t index) {
  Rng rng(seed * 0x9e3779b97f4a7c15ULL + uint64_t(index) * 0xd1b54a32d192ed03ULL + 1);
  TriMesh m = synth_shape(category, rng);
  m.source = category + "_" + std::to_string(index);
  return m;
}

}  // namespace genudc
