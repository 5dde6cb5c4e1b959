// A k-d tree over 3D points (nanoflann underneath) for k-NN and radius queries. It indexes a span
// the caller owns and keeps alive; distances are Euclidean, returned squared as nanoflann does.
#pragma once

#include <cstdint>
#include <memory>
#include <span>
#include <utility>
#include <vector>

#include <Eigen/Core>

namespace scanmerge::geom {

struct Neighbor {
  uint32_t index;
  float distance_squared;
};

class KdTree {
 public:
  explicit KdTree(std::span<const Eigen::Vector3f> points);
  ~KdTree();
  KdTree(KdTree&&) noexcept;
  KdTree& operator=(KdTree&&) noexcept;

  size_t size() const;
  // The nearest point; false when the tree is empty.
  bool Nearest(const Eigen::Vector3f& query, Neighbor* nearest) const;
  // Up to k nearest points, nearest first.
  std::vector<Neighbor> Knn(const Eigen::Vector3f& query, size_t k) const;
  // All points within `radius` (not squared), nearest first.
  std::vector<Neighbor> Radius(const Eigen::Vector3f& query, float radius) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace scanmerge::geom
