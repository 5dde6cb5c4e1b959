#include "optimize/umeyama.h"

#include <cmath>
#include <limits>
#include <random>
#include <stdexcept>
#include <vector>

#include <gtest/gtest.h>

namespace scanmerge::optimize {
namespace {

Eigen::Quaterniond RandomRotation(std::mt19937& rng) {
  std::normal_distribution<double> n(0.0, 1.0);
  return Eigen::Quaterniond(n(rng), n(rng), n(rng), n(rng)).normalized();
}

std::vector<Eigen::Vector3d> RandomPoints(std::mt19937& rng, int count, double half_size) {
  std::uniform_real_distribution<double> u(-half_size, half_size);
  std::vector<Eigen::Vector3d> points;
  for (int i = 0; i < count; ++i) points.emplace_back(u(rng), u(rng), u(rng));
  return points;
}

std::vector<Eigen::Vector3d> Apply(const geom::Sim3& t,
                                   const std::vector<Eigen::Vector3d>& points) {
  std::vector<Eigen::Vector3d> out;
  for (const Eigen::Vector3d& p : points) out.push_back(t * p);
  return out;
}

double SquaredResidualSum(const geom::Sim3& t, const std::vector<Eigen::Vector3d>& source,
                          const std::vector<Eigen::Vector3d>& target) {
  double sum = 0.0;
  for (size_t i = 0; i < source.size(); ++i) sum += (target[i] - t * source[i]).squaredNorm();
  return sum;
}

void ExpectSim3Near(const geom::Sim3& actual, const geom::Sim3& expected, double tolerance) {
  EXPECT_NEAR(geom::AngleBetween(actual.rotation, expected.rotation), 0.0, tolerance);
  EXPECT_NEAR(actual.scale, expected.scale, tolerance);
  EXPECT_NEAR((actual.translation - expected.translation).norm(), 0.0, tolerance);
}

// Every small step of each of the 7 parameters away from `estimate` raises the cost (or, for the
// rigid fit, of the 6 without scale): the estimate is a local minimum, and Umeyama's is the global
// one.
void ExpectLeastSquaresMinimum(const geom::Sim3& estimate,
                               const std::vector<Eigen::Vector3d>& source,
                               const std::vector<Eigen::Vector3d>& target, bool with_scale) {
  const double cost = SquaredResidualSum(estimate, source, target);
  for (double step : {1e-4, -1e-4}) {
    for (int axis = 0; axis < 3; ++axis) {
      geom::Sim3 rotated = estimate;
      rotated.rotation = Eigen::Quaterniond(Eigen::AngleAxisd(step, Eigen::Vector3d::Unit(axis))) *
                         estimate.rotation;
      EXPECT_GT(SquaredResidualSum(rotated, source, target), cost) << "rotation axis " << axis;
      geom::Sim3 shifted = estimate;
      shifted.translation += step * Eigen::Vector3d::Unit(axis);
      EXPECT_GT(SquaredResidualSum(shifted, source, target), cost) << "translation axis " << axis;
    }
    if (with_scale) {
      geom::Sim3 scaled = estimate;
      scaled.scale *= 1.0 + step;
      EXPECT_GT(SquaredResidualSum(scaled, source, target), cost) << "scale";
    }
  }
}

TEST(Umeyama, RecoversKnownSimilarityExactly) {
  std::mt19937 rng(1);
  for (int trial = 0; trial < 50; ++trial) {
    const geom::Sim3 truth(0.2 + 0.1 * trial, RandomRotation(rng),
                           20.0 * Eigen::Vector3d::Random());
    const std::vector<Eigen::Vector3d> source = RandomPoints(rng, 3 + trial, 10.0);
    const std::optional<geom::Sim3> estimate = EstimateSim3(source, Apply(truth, source));
    ASSERT_TRUE(estimate.has_value());
    ExpectSim3Near(*estimate, truth, 1e-9);
  }
}

TEST(Umeyama, RecoversHalfTurn) {
  // A rotation by pi, where U V^T is far from the identity and the quaternion's w is 0.
  std::mt19937 rng(2);
  const geom::Sim3 truth(
      1.5, Eigen::Quaterniond(Eigen::AngleAxisd(M_PI, Eigen::Vector3d(1, 2, 3).normalized())),
      Eigen::Vector3d(1, -2, 3));
  const std::vector<Eigen::Vector3d> source = RandomPoints(rng, 10, 5.0);
  const std::optional<geom::Sim3> estimate = EstimateSim3(source, Apply(truth, source));
  ASSERT_TRUE(estimate.has_value());
  ExpectSim3Near(*estimate, truth, 1e-9);
}

TEST(Umeyama, RecoversFromCoplanarPoints) {
  // Coplanar points leave the cross-covariance at rank 2; the sign of the third axis must then come
  // from det(U) det(V), or half the cases come out mirrored in the plane.
  std::mt19937 rng(3);
  for (int trial = 0; trial < 50; ++trial) {
    std::vector<Eigen::Vector3d> source = RandomPoints(rng, 6, 4.0);
    for (Eigen::Vector3d& p : source) p.z() = 0.0;
    const geom::Sim3 truth(0.7, RandomRotation(rng), Eigen::Vector3d::Random());
    const std::optional<geom::Sim3> estimate = EstimateSim3(source, Apply(truth, source));
    ASSERT_TRUE(estimate.has_value());
    ExpectSim3Near(*estimate, truth, 1e-9);
  }
}

TEST(Umeyama, MirroredTargetGivesBestProperRotation) {
  // The target is the source mirrored through a plane: a reflection would fit exactly, but a
  // rotation cannot, so the cost stays positive and the estimate is the least-squares rotation.
  std::mt19937 rng(4);
  const std::vector<Eigen::Vector3d> source = RandomPoints(rng, 20, 3.0);
  std::vector<Eigen::Vector3d> target = source;
  for (Eigen::Vector3d& p : target) p.x() = -p.x();
  for (bool with_scale : {true, false}) {
    const std::optional<geom::Sim3> estimate = EstimateSim3(source, target, with_scale);
    ASSERT_TRUE(estimate.has_value());
    EXPECT_GT(SquaredResidualSum(*estimate, source, target), 1.0);
    EXPECT_NEAR(estimate->rotation.norm(), 1.0, 1e-12);
    ExpectLeastSquaresMinimum(*estimate, source, target, with_scale);
  }
}

TEST(Umeyama, NoisyCorrespondencesGiveLeastSquaresAnswer) {
  std::mt19937 rng(5);
  std::normal_distribution<double> noise(0.0, 0.05);
  const geom::Sim3 truth(2.5, RandomRotation(rng), Eigen::Vector3d(10, -4, 7));
  const std::vector<Eigen::Vector3d> source = RandomPoints(rng, 40, 5.0);
  std::vector<Eigen::Vector3d> target = Apply(truth, source);
  for (Eigen::Vector3d& p : target) p += Eigen::Vector3d(noise(rng), noise(rng), noise(rng));

  const std::optional<geom::Sim3> estimate = EstimateSim3(source, target);
  ASSERT_TRUE(estimate.has_value());
  EXPECT_LT(SquaredResidualSum(*estimate, source, target),
            SquaredResidualSum(truth, source, target));
  ExpectLeastSquaresMinimum(*estimate, source, target, true);
  ExpectSim3Near(*estimate, truth, 0.05);
}

TEST(Umeyama, RigidVariantKeepsUnitScale) {
  std::mt19937 rng(6);
  const std::vector<Eigen::Vector3d> source = RandomPoints(rng, 30, 5.0);
  const geom::Sim3 rigid(1.0, RandomRotation(rng), Eigen::Vector3d(3, 2, 1));
  const std::optional<geom::Sim3> exact = EstimateSim3(source, Apply(rigid, source), false);
  ASSERT_TRUE(exact.has_value());
  ExpectSim3Near(*exact, rigid, 1e-9);

  // On scaled data the rigid fit keeps s = 1 (the similarity fit would not), its rotation is still
  // the true one (Umeyama's R does not depend on s), and it is the least-squares rigid motion.
  std::normal_distribution<double> noise(0.0, 0.02);
  const geom::Sim3 scaled(1.3, rigid.rotation, rigid.translation);
  std::vector<Eigen::Vector3d> target = Apply(scaled, source);
  for (Eigen::Vector3d& p : target) p += Eigen::Vector3d(noise(rng), noise(rng), noise(rng));
  const std::optional<geom::Sim3> fit = EstimateSim3(source, target, false);
  ASSERT_TRUE(fit.has_value());
  EXPECT_EQ(fit->scale, 1.0);
  EXPECT_LT(geom::AngleBetween(fit->rotation, rigid.rotation), 0.01);
  ExpectLeastSquaresMinimum(*fit, source, target, false);
  EXPECT_NEAR(EstimateSim3(source, target, true)->scale, 1.3, 0.01);
}

TEST(Umeyama, WeightsSelectAndRepeatPairs) {
  std::mt19937 rng(7);
  const geom::Sim3 truth(0.9, RandomRotation(rng), Eigen::Vector3d(0, 1, 2));
  std::vector<Eigen::Vector3d> source = RandomPoints(rng, 12, 5.0);
  std::vector<Eigen::Vector3d> target = Apply(truth, source);
  // Two wild pairs with weight 0 take no part.
  source.emplace_back(100, 100, 100);
  target.emplace_back(-50, 3, 9);
  source.emplace_back(1, 2, 3);
  target.emplace_back(7, 7, 7);
  std::vector<double> weights(source.size(), 1.0);
  weights[12] = weights[13] = 0.0;
  const std::optional<geom::Sim3> masked = EstimateSim3Weighted(source, target, weights);
  ASSERT_TRUE(masked.has_value());
  ExpectSim3Near(*masked, truth, 1e-9);

  // A weight of 2 is the pair taken twice.
  std::normal_distribution<double> noise(0.0, 0.1);
  for (Eigen::Vector3d& p : target) p += Eigen::Vector3d(noise(rng), noise(rng), noise(rng));
  std::vector<double> doubled(source.size(), 1.0);
  doubled[0] = 2.0;
  std::vector<Eigen::Vector3d> source_repeated = source;
  std::vector<Eigen::Vector3d> target_repeated = target;
  source_repeated.push_back(source[0]);
  target_repeated.push_back(target[0]);
  const std::optional<geom::Sim3> weighted = EstimateSim3Weighted(source, target, doubled);
  const std::optional<geom::Sim3> repeated = EstimateSim3(source_repeated, target_repeated);
  ASSERT_TRUE(weighted.has_value());
  ASSERT_TRUE(repeated.has_value());
  ExpectSim3Near(*weighted, *repeated, 1e-9);
}

TEST(Umeyama, RejectsDegenerateInput) {
  const std::vector<Eigen::Vector3d> empty;
  EXPECT_FALSE(EstimateSim3(empty, empty).has_value());
  const std::vector<Eigen::Vector3d> two = {{0, 0, 0}, {1, 0, 0}};
  EXPECT_FALSE(EstimateSim3(two, two).has_value());

  const std::vector<Eigen::Vector3d> collinear = {{0, 0, 0}, {1, 1, 1}, {2, 2, 2}, {-3, -3, -3}};
  const std::vector<Eigen::Vector3d> triangle = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {1, 1, 1}};
  EXPECT_FALSE(EstimateSim3(collinear, triangle).has_value());
  EXPECT_FALSE(EstimateSim3(triangle, collinear).has_value());
  EXPECT_FALSE(EstimateSim3(collinear, collinear, false).has_value());

  const std::vector<Eigen::Vector3d> coincident(4, Eigen::Vector3d(5, 5, 5));
  EXPECT_FALSE(EstimateSim3(coincident, triangle).has_value());
  EXPECT_FALSE(EstimateSim3(triangle, coincident).has_value());
  EXPECT_FALSE(EstimateSim3(triangle, coincident, false).has_value());

  std::vector<Eigen::Vector3d> with_nan = triangle;
  with_nan[1].y() = std::numeric_limits<double>::quiet_NaN();
  EXPECT_FALSE(EstimateSim3(with_nan, triangle).has_value());
  std::vector<Eigen::Vector3d> with_inf = triangle;
  with_inf[2].x() = std::numeric_limits<double>::infinity();
  EXPECT_FALSE(EstimateSim3(triangle, with_inf).has_value());

  // Weight 0 on one of four leaves 3 pairs, weight 0 on two leaves 2.
  EXPECT_TRUE(EstimateSim3Weighted(triangle, triangle, std::vector<double>{1, 1, 1, 0}));
  EXPECT_FALSE(EstimateSim3Weighted(triangle, triangle, std::vector<double>{1, 1, 0, 0}));
  EXPECT_FALSE(EstimateSim3Weighted(triangle, triangle, std::vector<double>{0, 0, 0, 0}));
}

TEST(Umeyama, ThrowsOnMismatchedInput) {
  const std::vector<Eigen::Vector3d> three = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}};
  const std::vector<Eigen::Vector3d> four = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {0, 0, 1}};
  EXPECT_THROW(EstimateSim3(three, four), std::invalid_argument);
  EXPECT_THROW(EstimateSim3Weighted(three, three, std::vector<double>{1, 1}),
               std::invalid_argument);
  EXPECT_THROW(EstimateSim3Weighted(three, three, std::vector<double>{1, -1, 1}),
               std::invalid_argument);
  EXPECT_THROW(
      EstimateSim3Weighted(three, three,
                           std::vector<double>{1, std::numeric_limits<double>::quiet_NaN(), 1}),
      std::invalid_argument);
}

}  // namespace
}  // namespace scanmerge::optimize
