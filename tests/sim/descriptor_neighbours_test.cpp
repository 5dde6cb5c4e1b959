#include "sim/descriptor_neighbours.h"

#include <cmath>
#include <cstdint>
#include <limits>
#include <random>
#include <stdexcept>
#include <vector>

#include <gtest/gtest.h>
#include <Eigen/Core>

namespace scanmerge::sim {
namespace {

constexpr int kSize = kSiftDescriptorSize;

// Descriptors with given values in their first entries, zero elsewhere.
std::vector<uint8_t> Descriptors(const std::vector<std::vector<uint8_t>>& heads) {
  std::vector<uint8_t> bytes(heads.size() * kSize, 0);
  for (size_t i = 0; i < heads.size(); ++i) {
    for (size_t k = 0; k < heads[i].size(); ++k) bytes[i * kSize + k] = heads[i][k];
  }
  return bytes;
}

TEST(DescriptorNeighbours, KnownDistances) {
  // a0 = (3, 4), a1 = (0, 0); b0 = (0, 0), b1 = (3, 0), b2 = (3, 5).
  const std::vector<uint8_t> a = Descriptors({{3, 4}, {0, 0}});
  const std::vector<uint8_t> b = Descriptors({{0, 0}, {3, 0}, {3, 5}});
  std::vector<NearestDescriptors> of_a, of_b;
  DescriptorNeighbours(a, b, &of_a, &of_b);
  ASSERT_EQ(of_a.size(), 2u);
  ASSERT_EQ(of_b.size(), 3u);
  // a0 to b: 25, 16, 1.
  EXPECT_EQ(of_a[0].arg, 2);
  EXPECT_EQ(of_a[0].best, 1);
  EXPECT_EQ(of_a[0].second, 16);
  // a1 to b: 0, 9, 34.
  EXPECT_EQ(of_a[1].arg, 0);
  EXPECT_EQ(of_a[1].best, 0);
  EXPECT_EQ(of_a[1].second, 9);
  // b1 to a: 16, 9.
  EXPECT_EQ(of_b[1].arg, 1);
  EXPECT_EQ(of_b[1].best, 9);
  EXPECT_EQ(of_b[1].second, 16);
  // b2 to a: 1, 34.
  EXPECT_EQ(of_b[2].arg, 0);
  EXPECT_EQ(of_b[2].best, 1);
  EXPECT_EQ(of_b[2].second, 34);
}

TEST(DescriptorNeighbours, TiesGoToTheLowestIndexAndSecondEqualsBest) {
  const std::vector<uint8_t> a = Descriptors({{10}, {10}, {10}, {10}, {10}});
  const std::vector<uint8_t> b = Descriptors({{1}, {10}, {10}});
  std::vector<NearestDescriptors> of_a, of_b;
  DescriptorNeighbours(a, b, &of_a, &of_b);
  for (const NearestDescriptors& n : of_a) {
    EXPECT_EQ(n.arg, 1);
    EXPECT_EQ(n.best, 0);
    EXPECT_EQ(n.second, 0);
  }
  EXPECT_EQ(of_b[0].arg, 0);
  EXPECT_EQ(of_b[0].best, 81);
  EXPECT_EQ(of_b[0].second, 81);
  EXPECT_EQ(of_b[2].arg, 0);
}

TEST(DescriptorNeighbours, EmptySetsAndBadSizes) {
  std::vector<NearestDescriptors> of_a(3), of_b(3);
  const std::vector<uint8_t> one = Descriptors({{1}});
  DescriptorNeighbours({}, one, &of_a, &of_b);
  EXPECT_TRUE(of_a.empty());
  ASSERT_EQ(of_b.size(), 1u);
  EXPECT_EQ(of_b[0].arg, -1);
  const std::vector<uint8_t> bad(kSize + 1, 0);
  EXPECT_THROW(DescriptorNeighbours(bad, one, &of_a, &of_b), std::invalid_argument);
  EXPECT_THROW(DescriptorNeighbours(one, bad, &of_a, &of_b), std::invalid_argument);
}

// The float distance matrix the simulator used before, |a|^2 + |b|^2 - 2 a.b by one product,
// scanned row by row and column by column.
void FloatReference(const std::vector<uint8_t>& a, const std::vector<uint8_t>& b,
                    std::vector<NearestDescriptors>* of_a, std::vector<NearestDescriptors>* of_b) {
  const int na = static_cast<int>(a.size() / kSize), nb = static_cast<int>(b.size() / kSize);
  Eigen::MatrixXf da(kSize, na), db(kSize, nb);
  for (int i = 0; i < na * kSize; ++i) da.data()[i] = a[i];
  for (int i = 0; i < nb * kSize; ++i) db.data()[i] = b[i];
  Eigen::MatrixXf d2 = -2.0f * (da.transpose() * db);
  d2.colwise() += da.colwise().squaredNorm().transpose();
  d2.rowwise() += db.colwise().squaredNorm();
  auto scan = [](auto distance, int count, NearestDescriptors* n) {
    float best = std::numeric_limits<float>::infinity(), second = best;
    for (int k = 0; k < count; ++k) {
      const float d = distance(k);
      if (d < best) {
        second = best;
        best = d;
        n->arg = k;
      } else if (d < second) {
        second = d;
      }
    }
    constexpr int32_t kNone = std::numeric_limits<int32_t>::max();
    n->best = std::isfinite(best) ? static_cast<int32_t>(best) : kNone;
    n->second = std::isfinite(second) ? static_cast<int32_t>(second) : kNone;
  };
  of_a->assign(na, {});
  of_b->assign(nb, {});
  for (int i = 0; i < na; ++i) scan([&](int j) { return d2(i, j); }, nb, &(*of_a)[i]);
  for (int j = 0; j < nb; ++j) scan([&](int i) { return d2(i, j); }, na, &(*of_b)[j]);
}

TEST(DescriptorNeighbours, SameAsTheFloatDistanceMatrix) {
  // SIFT-like descriptors: sparse, values up to 255, norms near 512; counts off the kernel's tiles.
  std::mt19937 rng(7);
  auto random_descriptors = [&](int count) {
    std::vector<uint8_t> bytes(static_cast<size_t>(count) * kSize);
    for (uint8_t& v : bytes) v = (rng() % 3 == 0) ? static_cast<uint8_t>(rng() % 256) : 0;
    // A few duplicates, so that ties occur.
    for (int k = 0; k < kSize && count > 3; ++k) bytes[3 * kSize + k] = bytes[k];
    return bytes;
  };
  for (const auto& [na, nb] : {std::pair{37, 53}, std::pair{64, 2}, std::pair{1, 9}}) {
    const std::vector<uint8_t> a = random_descriptors(na), b = random_descriptors(nb);
    std::vector<NearestDescriptors> of_a, of_b, ref_a, ref_b;
    DescriptorNeighbours(a, b, &of_a, &of_b);
    FloatReference(a, b, &ref_a, &ref_b);
    ASSERT_EQ(of_a.size(), ref_a.size());
    ASSERT_EQ(of_b.size(), ref_b.size());
    for (int i = 0; i < na; ++i) {
      EXPECT_EQ(of_a[i].arg, ref_a[i].arg) << i;
      EXPECT_EQ(of_a[i].best, ref_a[i].best) << i;
      if (nb > 1) {
        EXPECT_EQ(of_a[i].second, ref_a[i].second) << i;
      }
    }
    for (int j = 0; j < nb; ++j) {
      EXPECT_EQ(of_b[j].arg, ref_b[j].arg) << j;
      EXPECT_EQ(of_b[j].best, ref_b[j].best) << j;
      if (na > 1) {
        EXPECT_EQ(of_b[j].second, ref_b[j].second) << j;
      }
    }
  }
}

TEST(DescriptorNeighbours, LargestDistancesStayExact) {
  // All 255 against all 0: |a|^2 = 128 * 255^2 = 8323200, the largest a distance can be.
  const std::vector<uint8_t> a(2 * kSize, 255), b(3 * kSize, 0);
  std::vector<NearestDescriptors> of_a, of_b;
  DescriptorNeighbours(a, b, &of_a, &of_b);
  EXPECT_EQ(of_a[1].best, 8323200);
  EXPECT_EQ(of_a[1].second, 8323200);
  EXPECT_EQ(of_b[2].best, 8323200);
  EXPECT_EQ(static_cast<int32_t>(static_cast<float>(of_b[2].best)), 8323200);
}

}  // namespace
}  // namespace scanmerge::sim
