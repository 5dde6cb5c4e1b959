#include "geom/kdtree.h"

#include <nanoflann.hpp>

namespace scanmerge::geom {

struct KdTree::Impl {
  struct Adaptor {
    std::span<const Eigen::Vector3f> points;
    size_t kdtree_get_point_count() const { return points.size(); }
    float kdtree_get_pt(size_t i, size_t dim) const { return points[i][dim]; }
    template <class BBox>
    bool kdtree_get_bbox(BBox&) const {
      return false;
    }
  };
  using Tree = nanoflann::KDTreeSingleIndexAdaptor<nanoflann::L2_Simple_Adaptor<float, Adaptor>,
                                                   Adaptor, 3, uint32_t>;

  explicit Impl(std::span<const Eigen::Vector3f> points)
      : adaptor{points}, tree(3, adaptor, nanoflann::KDTreeSingleIndexAdaptorParams(16)) {}

  Adaptor adaptor;
  Tree tree;
};

KdTree::KdTree(std::span<const Eigen::Vector3f> points) : impl_(std::make_unique<Impl>(points)) {}
KdTree::~KdTree() = default;
KdTree::KdTree(KdTree&&) noexcept = default;
KdTree& KdTree::operator=(KdTree&&) noexcept = default;

size_t KdTree::size() const { return impl_->adaptor.points.size(); }

bool KdTree::Nearest(const Eigen::Vector3f& query, Neighbor* nearest) const {
  if (size() == 0) return false;
  uint32_t index = 0;
  float distance_squared = 0.0f;
  impl_->tree.knnSearch(query.data(), 1, &index, &distance_squared);
  *nearest = {index, distance_squared};
  return true;
}

std::vector<Neighbor> KdTree::Knn(const Eigen::Vector3f& query, size_t k) const {
  k = std::min(k, size());
  std::vector<uint32_t> indices(k);
  std::vector<float> distances(k);
  const size_t found =
      k == 0 ? 0 : impl_->tree.knnSearch(query.data(), k, indices.data(), distances.data());
  std::vector<Neighbor> result(found);
  for (size_t i = 0; i < found; ++i) result[i] = {indices[i], distances[i]};
  return result;
}

std::vector<Neighbor> KdTree::Radius(const Eigen::Vector3f& query, float radius) const {
  std::vector<std::pair<uint32_t, float>> matches;
  if (size() != 0) {
    nanoflann::SearchParams params;
    params.sorted = true;
    impl_->tree.radiusSearch(query.data(), radius * radius, matches, params);
  }
  std::vector<Neighbor> result(matches.size());
  for (size_t i = 0; i < matches.size(); ++i) result[i] = {matches[i].first, matches[i].second};
  return result;
}

}  // namespace scanmerge::geom
