// Exact nearest-neighbour and radius queries over a fixed point set: an implicit kd-tree (the median
// point of each range is the node, split along the range's widest axis). Build O(n log n).
// Used by the sharp-edge metrics (udc/edge_metrics.h), which compare samples with samples.
#pragma once
#include <cstdint>
#include <functional>
#include <vector>

#include "mesh.h"

namespace genudc {

class PointTree {
 public:
  explicit PointTree(std::vector<Vec3d> points);
  size_t size() const { return pts_.size(); }
  // Squared distance to the nearest point (INFINITY for an empty tree) and its index in *index.
  double nearest(const Vec3d& q, int32_t* index = nullptr) const;
  // Calls visit(i) for the points with |p_i - q|^2 <= r2 until visit returns true; true if it did.
  bool any_within(const Vec3d& q, double r2, const std::function<bool(int32_t)>& visit) const;

 private:
  std::vector<Vec3d> pts_;     // in tree order
  std::vector<int32_t> id_;    // original index of each tree slot
  std::vector<uint8_t> axis_;  // split axis of the node at each slot (inner nodes only)
  void build(int lo, int hi);
  void nearest(int lo, int hi, const Vec3d& q, double& best, int32_t& at) const;
  bool any_within(int lo, int hi, const Vec3d& q, double r2, const std::function<bool(int32_t)>& visit) const;
};

}  // namespace genudc
