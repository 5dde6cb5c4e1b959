#include "geom/kdtree.h"

#include <algorithm>
#include <random>

#include <gtest/gtest.h>

namespace scanmerge::geom {
namespace {

std::vector<Eigen::Vector3f> RandomPoints(size_t n, uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> u(-1.0f, 1.0f);
  std::vector<Eigen::Vector3f> points(n);
  for (auto& p : points) p = {u(rng), u(rng), u(rng)};
  return points;
}

TEST(KdTree, MatchesBruteForce) {
  const auto points = RandomPoints(2000, 1);
  const KdTree tree(points);
  const auto queries = RandomPoints(50, 2);
  for (const Eigen::Vector3f& q : queries) {
    std::vector<std::pair<float, uint32_t>> brute;
    for (uint32_t i = 0; i < points.size(); ++i)
      brute.push_back({(points[i] - q).squaredNorm(), i});
    std::sort(brute.begin(), brute.end());

    Neighbor nearest;
    ASSERT_TRUE(tree.Nearest(q, &nearest));
    EXPECT_EQ(nearest.index, brute[0].second);

    const auto knn = tree.Knn(q, 5);
    ASSERT_EQ(knn.size(), 5u);
    for (int k = 0; k < 5; ++k) EXPECT_EQ(knn[k].index, brute[k].second);

    const float radius = 0.2f;
    const auto within = tree.Radius(q, radius);
    const size_t expected = std::count_if(brute.begin(), brute.end(),
                                          [&](auto& b) { return b.first <= radius * radius; });
    EXPECT_EQ(within.size(), expected);
    for (size_t k = 0; k < within.size(); ++k)
      EXPECT_NEAR(within[k].distance_squared, brute[k].first, 1e-6);
  }
}

TEST(KdTree, EmptyTree) {
  const std::vector<Eigen::Vector3f> none;
  const KdTree tree(none);
  Neighbor nearest;
  EXPECT_FALSE(tree.Nearest({0, 0, 0}, &nearest));
  EXPECT_TRUE(tree.Knn({0, 0, 0}, 3).empty());
  EXPECT_TRUE(tree.Radius({0, 0, 0}, 1.0f).empty());
}

}  // namespace
}  // namespace scanmerge::geom
