#include "optimize/ransac.h"

#include <algorithm>
#include <climits>
#include <cmath>
#include <limits>
#include <random>
#include <stdexcept>
#include <vector>

#include <gtest/gtest.h>

#include "optimize/umeyama.h"

namespace scanmerge::optimize {
namespace {

// Correspondences in a 20 m cube: the inliers are truth * source plus Gaussian noise, the outliers
// random points of the target's extent, and is_inlier says which is which.
struct Problem {
  geom::Sim3 truth;
  std::vector<Eigen::Vector3d> source;
  std::vector<Eigen::Vector3d> target;
  std::vector<bool> is_inlier;
};

Problem MakeProblem(int count, double outlier_ratio, double noise_sigma, uint32_t seed,
                    double scale = 0.8) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> coord(-10.0, 10.0);
  std::normal_distribution<double> gauss(0.0, 1.0);
  Problem p;
  p.truth = geom::Sim3(
      scale, Eigen::Quaterniond(Eigen::AngleAxisd(0.7, Eigen::Vector3d(1, -2, 0.5).normalized())),
      Eigen::Vector3d(5, -3, 2));
  const int num_outliers = static_cast<int>(std::lround(outlier_ratio * count));
  for (int i = 0; i < count; ++i) {
    const Eigen::Vector3d x(coord(rng), coord(rng), coord(rng));
    p.source.push_back(x);
    p.is_inlier.push_back(i >= num_outliers);
    if (i < num_outliers) {
      p.target.push_back(p.truth * Eigen::Vector3d(coord(rng), coord(rng), coord(rng)));
    } else {
      p.target.push_back(p.truth * x +
                         noise_sigma * Eigen::Vector3d(gauss(rng), gauss(rng), gauss(rng)));
    }
  }
  // Mix the inliers among the outliers, so that nothing depends on their order.
  std::vector<int> order(count);
  for (int i = 0; i < count; ++i) order[i] = i;
  std::shuffle(order.begin(), order.end(), rng);
  Problem mixed = p;
  for (int i = 0; i < count; ++i) {
    mixed.source[i] = p.source[order[i]];
    mixed.target[i] = p.target[order[i]];
    mixed.is_inlier[i] = p.is_inlier[order[i]];
  }
  return mixed;
}

bool Recovered(const Sim3RansacResult& result, const geom::Sim3& truth) {
  return result.success() && geom::AngleBetween(result.sim3.rotation, truth.rotation) < 1e-3 &&
         std::abs(result.sim3.scale - truth.scale) < 1e-3 &&
         (result.sim3.translation - truth.translation).norm() < 1e-2;
}

// The inlier set is the true one: every true inlier, and outliers only where they happen to lie
// within the threshold (here with some margin for the estimate's own error).
void ExpectTrueInlierSet(const Sim3RansacResult& result, const Problem& p, double threshold) {
  std::vector<bool> found(p.source.size(), false);
  for (int i : result.inliers) found[i] = true;
  for (size_t i = 0; i < p.source.size(); ++i) {
    if (p.is_inlier[i]) {
      EXPECT_TRUE(found[i]) << "true inlier " << i << " missed";
    } else if (found[i]) {
      EXPECT_LT((p.target[i] - p.truth * p.source[i]).norm(), threshold * 1.2)
          << "outlier " << i << " taken as an inlier";
    }
  }
}

TEST(Sim3Ransac, RecoversSimilarityWithSeventyPercentOutliers) {
  // With the paper's 100 samples and 70 % outliers a run succeeds with probability about 92 % (the
  // all-inlier chance of a sample without replacement is 60*59*58 / (200*199*198) = 0.026); the
  // seed fixes the outcome, and the statistical test below checks the rate itself.
  const Problem p = MakeProblem(200, 0.7, 0.01, 11);
  Sim3RansacOptions options;
  options.seed = 3;
  const Sim3RansacResult result = EstimateSim3Ransac(p.source, p.target, options);
  ASSERT_TRUE(Recovered(result, p.truth)) << result.Summary();
  ExpectTrueInlierSet(result, p, options.inlier_threshold);
  EXPECT_EQ(result.num_inliers, static_cast<int>(result.inliers.size()));
  EXPECT_TRUE(std::is_sorted(result.inliers.begin(), result.inliers.end()));
  EXPECT_EQ(result.num_samples_tried, 100);
  EXPECT_GE(result.num_refits, 1);
  // Residual statistics of 3D Gaussian noise of 1 cm per axis: rms about 1.7 cm.
  EXPECT_GT(result.residual_rms, 0.01);
  EXPECT_LT(result.residual_rms, 0.025);
  EXPECT_LE(result.residual_median, result.residual_max);
  EXPECT_LE(result.residual_max, options.inlier_threshold);
  // The refit is the least-squares similarity of the inliers it reports.
  std::vector<Eigen::Vector3d> source, target;
  for (int i : result.inliers) {
    source.push_back(p.source[i]);
    target.push_back(p.target[i]);
  }
  const geom::Sim3 refit = *EstimateSim3(source, target);
  EXPECT_NEAR(geom::AngleBetween(refit.rotation, result.sim3.rotation), 0.0, 1e-12);
  EXPECT_NEAR(refit.scale, result.sim3.scale, 1e-12);
}

TEST(Sim3Ransac, MoreSamplesRecoverEverySeed) {
  // 1000 samples at an all-inlier chance of 0.026 a sample miss with probability 3e-12.
  for (uint32_t seed = 0; seed < 20; ++seed) {
    const Problem p = MakeProblem(200, 0.7, 0.01, 100 + seed);
    Sim3RansacOptions options;
    options.num_samples = 1000;
    options.seed = seed;
    const Sim3RansacResult result = EstimateSim3Ransac(p.source, p.target, options);
    EXPECT_TRUE(Recovered(result, p.truth)) << "seed " << seed << ": " << result.Summary();
    ExpectTrueInlierSet(result, p, options.inlier_threshold);
  }
}

TEST(Sim3Ransac, SuccessRateMatchesSampleCount) {
  // 100 points with 30 inliers: a sample is all inliers with probability 30*29*28 / (100*99*98) =
  // 0.0251, so 100 samples succeed with probability 1 - (1 - 0.0251)^100 = 0.921. Over 300 seeds
  // that is 276 +- 4.7; a sampler that repeats its samples or a scoring that loses good models
  // would leave this band.
  int successes = 0;
  const int runs = 300;
  for (int run = 0; run < runs; ++run) {
    const Problem p = MakeProblem(100, 0.7, 0.01, 1000 + run);
    Sim3RansacOptions options;
    options.seed = run;
    if (Recovered(EstimateSim3Ransac(p.source, p.target, options), p.truth)) ++successes;
  }
  EXPECT_GE(successes, 255);
  EXPECT_LE(successes, 294);
}

TEST(Sim3Ransac, ExactInliersGiveExactModel) {
  const Problem p = MakeProblem(300, 0.5, 0.0, 21);
  const Sim3RansacResult result = EstimateSim3Ransac(p.source, p.target);
  ASSERT_TRUE(result.success()) << result.Summary();
  EXPECT_NEAR(geom::AngleBetween(result.sim3.rotation, p.truth.rotation), 0.0, 1e-9);
  EXPECT_NEAR(result.sim3.scale, p.truth.scale, 1e-9);
  EXPECT_NEAR((result.sim3.translation - p.truth.translation).norm(), 0.0, 1e-9);
  EXPECT_LT(result.residual_max, 1e-9);
}

TEST(Sim3Ransac, InlierThresholdIsADistanceInTargetUnits) {
  // 100 exact pairs, then 10 each displaced by 0.09, 0.11 and 0.3 (target units) in random
  // directions: at the default 0.1 the first 10 join the exact ones, at 0.2 the second 10 too.
  const Problem exact = MakeProblem(100, 0.0, 0.0, 81);
  std::vector<Eigen::Vector3d> source = exact.source, target = exact.target;
  std::mt19937 rng(82);
  std::normal_distribution<double> gauss(0.0, 1.0);
  std::uniform_real_distribution<double> coord(-10.0, 10.0);
  for (double offset : {0.09, 0.11, 0.3}) {
    for (int k = 0; k < 10; ++k) {
      const Eigen::Vector3d x(coord(rng), coord(rng), coord(rng));
      const Eigen::Vector3d direction =
          Eigen::Vector3d(gauss(rng), gauss(rng), gauss(rng)).normalized();
      source.push_back(x);
      target.push_back(exact.truth * x + offset * direction);
    }
  }
  const auto expected = [](int count) {
    std::vector<int> ids(count);
    for (int i = 0; i < count; ++i) ids[i] = i;
    return ids;
  };
  Sim3RansacOptions options;
  Sim3RansacResult result = EstimateSim3Ransac(source, target, options);
  ASSERT_TRUE(result.success()) << result.Summary();
  EXPECT_EQ(result.inliers, expected(110));
  EXPECT_GT(result.residual_max, 0.08);
  EXPECT_LE(result.residual_max, 0.1);
  options.inlier_threshold = 0.2;
  result = EstimateSim3Ransac(source, target, options);
  ASSERT_TRUE(result.success()) << result.Summary();
  EXPECT_EQ(result.inliers, expected(120));
}

TEST(Sim3Ransac, RigidVariant) {
  const Problem p = MakeProblem(150, 0.5, 0.01, 31, 1.0);
  Sim3RansacOptions options;
  options.with_scale = false;
  options.seed = 5;
  const Sim3RansacResult result = EstimateSim3Ransac(p.source, p.target, options);
  ASSERT_TRUE(result.success()) << result.Summary();
  EXPECT_EQ(result.sim3.scale, 1.0);
  EXPECT_LT(geom::AngleBetween(result.sim3.rotation, p.truth.rotation), 1e-3);
  EXPECT_LT((result.sim3.translation - p.truth.translation).norm(), 1e-2);
}

TEST(Sim3Ransac, DeterministicForASeed) {
  const Problem p = MakeProblem(500, 0.6, 0.02, 41);
  Sim3RansacOptions options;
  options.seed = 77;
  const Sim3RansacResult a = EstimateSim3Ransac(p.source, p.target, options);
  const Sim3RansacResult b = EstimateSim3Ransac(p.source, p.target, options);
  EXPECT_EQ(a.status, b.status);
  EXPECT_EQ(a.inliers, b.inliers);
  EXPECT_EQ(a.sim3.scale, b.sim3.scale);
  EXPECT_EQ(a.sim3.rotation.coeffs(), b.sim3.rotation.coeffs());
  EXPECT_EQ(a.sim3.translation, b.sim3.translation);
  EXPECT_EQ(a.num_degenerate_samples, b.num_degenerate_samples);
  EXPECT_EQ(a.num_refits, b.num_refits);
}

TEST(Sim3Ransac, FailsCleanly) {
  const Problem p = MakeProblem(100, 0.0, 0.0, 51);
  const std::span<const Eigen::Vector3d> source(p.source), target(p.target);

  Sim3RansacResult result = EstimateSim3Ransac(source.first(2), target.first(2));
  EXPECT_EQ(result.status, Sim3RansacStatus::kTooFewCorrespondences);
  EXPECT_EQ(result.num_samples_tried, 0);
  // Fewer pairs than min_inliers (10) cannot succeed either.
  result = EstimateSim3Ransac(source.first(9), target.first(9));
  EXPECT_EQ(result.status, Sim3RansacStatus::kTooFewCorrespondences);
  EXPECT_FALSE(result.success());

  // All outliers: no model finds support (3 random pairs rarely even fit their own model).
  const Problem noise = MakeProblem(100, 1.0, 0.0, 52);
  result = EstimateSim3Ransac(noise.source, noise.target);
  EXPECT_EQ(result.status, Sim3RansacStatus::kTooFewInliers) << result.Summary();
  EXPECT_LT(result.num_inliers, 10);
  EXPECT_EQ(result.num_inliers, static_cast<int>(result.inliers.size()));
  EXPECT_NE(result.Summary().find("too few inliers"), std::string::npos);

  // Collinear points: every sample is degenerate.
  std::vector<Eigen::Vector3d> line;
  for (int i = 0; i < 50; ++i) line.emplace_back(0.1 * i, 0.2 * i, -0.1 * i);
  result = EstimateSim3Ransac(line, line);
  EXPECT_EQ(result.status, Sim3RansacStatus::kDegenerateSamples);
  EXPECT_EQ(result.num_samples_tried, 100);
  EXPECT_EQ(result.num_degenerate_samples, 100);
  EXPECT_TRUE(result.inliers.empty());
  // Without the spread check the solver itself rejects them.
  Sim3RansacOptions no_spread;
  no_spread.min_sample_spread = 0.0;
  result = EstimateSim3Ransac(line, line, no_spread);
  EXPECT_EQ(result.status, Sim3RansacStatus::kDegenerateSamples);
  EXPECT_EQ(result.num_degenerate_samples, 100);
}

TEST(Sim3Ransac, NonFinitePairsAreNeverInliers) {
  Problem p = MakeProblem(100, 0.2, 0.01, 61);
  p.target[7].x() = std::numeric_limits<double>::quiet_NaN();
  p.source[9].z() = std::numeric_limits<double>::infinity();
  const Sim3RansacResult result = EstimateSim3Ransac(p.source, p.target);
  ASSERT_TRUE(result.success()) << result.Summary();
  EXPECT_FALSE(std::binary_search(result.inliers.begin(), result.inliers.end(), 7));
  EXPECT_FALSE(std::binary_search(result.inliers.begin(), result.inliers.end(), 9));
  EXPECT_TRUE(std::isfinite(result.residual_rms));
}

TEST(Sim3Ransac, AdaptiveStoppingDrawsFewerSamples) {
  const Problem p = MakeProblem(400, 0.5, 0.01, 71);
  Sim3RansacOptions options;
  options.num_samples = 10000;
  options.adaptive_stopping = true;
  options.seed = 2;
  const Sim3RansacResult result = EstimateSim3Ransac(p.source, p.target, options);
  ASSERT_TRUE(Recovered(result, p.truth)) << result.Summary();
  // At inlier ratio 0.5 and confidence 0.99 the budget falls to 35 once a good model is seen.
  EXPECT_LT(result.num_samples_tried, 200);
  options.adaptive_stopping = false;
  EXPECT_EQ(EstimateSim3Ransac(p.source, p.target, options).num_samples_tried, 10000);
}

TEST(Sim3Ransac, RequiredSamples) {
  EXPECT_EQ(RequiredRansacSamples(0.3, 0.99), 169);
  EXPECT_EQ(RequiredRansacSamples(0.3, 0.9999), 337);
  EXPECT_EQ(RequiredRansacSamples(0.6, 0.99), 19);
  EXPECT_EQ(RequiredRansacSamples(0.5, 0.99), 35);
  EXPECT_EQ(RequiredRansacSamples(1.0, 0.99), 1);
  EXPECT_EQ(RequiredRansacSamples(0.0, 0.99), INT_MAX);
  EXPECT_EQ(RequiredRansacSamples(1e-9, 0.99), INT_MAX);
  EXPECT_EQ(RequiredRansacSamples(0.5, 0.99, 1), 7);
  EXPECT_THROW(RequiredRansacSamples(1.5, 0.99), std::invalid_argument);
  EXPECT_THROW(RequiredRansacSamples(0.5, 1.0), std::invalid_argument);
  EXPECT_THROW(RequiredRansacSamples(0.5, 0.9, 0), std::invalid_argument);
}

TEST(Sim3Ransac, RejectsBadOptionsAndInput) {
  const auto expect_bad = [](auto change) {
    Sim3RansacOptions options;
    change(options);
    EXPECT_THROW(options.Check(), std::invalid_argument);
  };
  expect_bad([](Sim3RansacOptions& o) { o.num_samples = 0; });
  expect_bad([](Sim3RansacOptions& o) { o.inlier_threshold = 0.0; });
  expect_bad(
      [](Sim3RansacOptions& o) { o.inlier_threshold = std::numeric_limits<double>::infinity(); });
  expect_bad([](Sim3RansacOptions& o) { o.min_inliers = 2; });
  expect_bad([](Sim3RansacOptions& o) { o.min_sample_spread = -1.0; });
  expect_bad([](Sim3RansacOptions& o) { o.max_refit_iterations = -1; });
  expect_bad([](Sim3RansacOptions& o) { o.confidence = 1.0; });
  EXPECT_NO_THROW(Sim3RansacOptions().Check());

  const std::vector<Eigen::Vector3d> three(3, Eigen::Vector3d::Zero());
  const std::vector<Eigen::Vector3d> four(4, Eigen::Vector3d::Zero());
  EXPECT_THROW(EstimateSim3Ransac(three, four), std::invalid_argument);
  Sim3RansacOptions bad;
  bad.num_samples = -5;
  EXPECT_THROW(EstimateSim3Ransac(three, three, bad), std::invalid_argument);
}

}  // namespace
}  // namespace scanmerge::optimize
