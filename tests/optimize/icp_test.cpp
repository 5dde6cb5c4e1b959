#include "optimize/icp.h"

#include <cmath>
#include <random>
#include <stdexcept>
#include <vector>

#include <gtest/gtest.h>

namespace scanmerge::optimize {
namespace {

constexpr double kPi = 3.14159265358979323846;

// A room corner with a ball in it: floor, two walls and a sphere fix all 7 degrees of freedom.
// `jitter` moves each sample off the grid (within its cell), so source and target differ.
std::vector<Eigen::Vector3d> Surface(double spacing, double jitter, std::mt19937& rng) {
  std::uniform_real_distribution<double> u(-0.5, 0.5);
  std::vector<Eigen::Vector3d> points;
  const int n = static_cast<int>(2.0 / spacing);
  for (int i = 0; i < n; ++i) {
    for (int j = 0; j < n; ++j) {
      const double a = (i + 0.5 + jitter * u(rng)) * spacing;
      const double b = (j + 0.5 + jitter * u(rng)) * spacing;
      points.emplace_back(a, b, 0.0);  // floor
      points.emplace_back(a, 0.0, b);  // wall y = 0
      points.emplace_back(0.0, a, b);  // wall x = 0
    }
  }
  const int rings = static_cast<int>(kPi * 0.4 / spacing);
  for (int i = 0; i < rings; ++i) {
    const double theta = (i + 0.5 + jitter * u(rng)) * kPi / rings;
    const int around = std::max(1, static_cast<int>(2 * kPi * 0.4 * std::sin(theta) / spacing));
    for (int j = 0; j < around; ++j) {
      const double phi = (j + jitter * u(rng)) * 2 * kPi / around;
      points.push_back(Eigen::Vector3d(1.0, 1.0, 0.6) +
                       0.4 * Eigen::Vector3d(std::sin(theta) * std::cos(phi),
                                             std::sin(theta) * std::sin(phi), std::cos(theta)));
    }
  }
  return points;
}

std::vector<Eigen::Vector3f> ToFloat(const std::vector<Eigen::Vector3d>& points) {
  std::vector<Eigen::Vector3f> out;
  for (const Eigen::Vector3d& p : points) out.push_back(p.cast<float>());
  return out;
}

// Every k-th point, mapped by source_from_target, with Gaussian noise.
std::vector<Eigen::Vector3d> Source(const std::vector<Eigen::Vector3d>& surface, int k,
                                    const geom::Sim3& source_from_target, double noise,
                                    std::mt19937& rng) {
  std::normal_distribution<double> n(0.0, noise);
  std::vector<Eigen::Vector3d> source;
  for (size_t i = 0; i < surface.size(); i += k) {
    source.push_back(source_from_target * (surface[i] + Eigen::Vector3d(n(rng), n(rng), n(rng))));
  }
  return source;
}

geom::Sim3 Perturbed(const geom::Sim3& t, double angle_deg, const Eigen::Vector3d& shift,
                     double scale_factor) {
  const Eigen::Quaterniond r(
      Eigen::AngleAxisd(angle_deg * kPi / 180, Eigen::Vector3d(1, 2, 3).normalized()));
  return geom::Sim3(t.scale * scale_factor, r * t.rotation, t.translation + shift);
}

TEST(SimilarityIcp, RecoversAKnownSimilarity) {
  std::mt19937 rng(1);
  const std::vector<Eigen::Vector3d> surface = Surface(0.02, 0.0, rng);
  const std::vector<Eigen::Vector3f> target = ToFloat(surface);
  const geom::KdTree tree(target);
  const geom::Sim3 target_from_source(
      1.04, Eigen::Quaterniond(Eigen::AngleAxisd(0.3, Eigen::Vector3d::UnitZ())),
      Eigen::Vector3d(0.2, -0.1, 0.05));
  const std::vector<Eigen::Vector3d> source =
      Source(surface, 7, target_from_source.Inverse(), 0.0, rng);
  IcpOptions options;
  IcpSummary summary;
  // Within half the grid spacing of the truth: point-to-point ICP on exact samples of planes
  // snaps to the nearest grid offset, so a larger start lands a grid step off.
  const geom::Sim3 start =
      Perturbed(target_from_source, 0.1, Eigen::Vector3d(0.003, -0.002, 0.002), 1.0015);
  const geom::Sim3 result = SimilarityIcp(source, target, tree, start, options, &summary);
  EXPECT_TRUE(summary.converged) << summary.BriefReport();
  EXPECT_NEAR(result.scale, 1.04, 1e-4);
  EXPECT_LT(geom::AngleBetween(result.rotation, target_from_source.rotation), 1e-4);
  EXPECT_LT((result.translation - target_from_source.translation).norm(), 1e-4);
  EXPECT_LT(summary.final_rms, 1e-4);
  EXPECT_GT(summary.initial_rms, 10 * summary.final_rms);
}

TEST(SimilarityIcp, NoisySourceLandsWithinTheNoise) {
  std::mt19937 rng(2);
  const std::vector<Eigen::Vector3d> surface = Surface(0.01, 0.0, rng);
  const std::vector<Eigen::Vector3f> target = ToFloat(surface);
  const geom::KdTree tree(target);
  const geom::Sim3 target_from_source(0.97, Eigen::Quaterniond::Identity(),
                                      Eigen::Vector3d(0.1, 0.0, 0.0));
  const std::vector<Eigen::Vector3d> source =
      Source(surface, 11, target_from_source.Inverse(), 0.002, rng);
  IcpSummary summary;
  const geom::Sim3 result = SimilarityIcp(
      source, target, tree, Perturbed(target_from_source, 1.0, Eigen::Vector3d(0.02, 0, 0), 1.0),
      IcpOptions(), &summary);
  EXPECT_NEAR(result.scale, 0.97, 3e-3) << summary.BriefReport();
  EXPECT_LT((result.translation - target_from_source.translation).norm(), 5e-3);
}

TEST(PointToPlaneIcp, RecoversAKnownRigidMotionOffTheSamples) {
  std::mt19937 rng(3);
  const std::vector<Eigen::Vector3d> dense = Surface(0.02, 0.0, rng);
  const std::vector<Eigen::Vector3f> target = ToFloat(dense);
  const geom::KdTree tree(target);
  const std::vector<Eigen::Vector3f> normals = EstimateNormals(target, tree);
  // Floor normals, away from the walls and the ball, are +-z.
  size_t floor = 0;
  for (size_t i = 0; i < dense.size(); ++i) {
    if ((dense[i] - Eigen::Vector3d(1.5, 0.5, 0.0)).norm() <
        (dense[floor] - Eigen::Vector3d(1.5, 0.5, 0.0)).norm()) {
      floor = i;
    }
  }
  EXPECT_NEAR(std::abs(normals[floor].z()), 1.0, 1e-4);
  // The source samples the same surfaces elsewhere (jittered), so no source point has a target
  // point under it: point-to-point would be biased, point-to-plane is not.
  const std::vector<Eigen::Vector3d> other = Surface(0.05, 0.9, rng);
  const geom::Sim3 target_from_source(
      1.5, Eigen::Quaterniond(Eigen::AngleAxisd(-0.2, Eigen::Vector3d::UnitX())),
      Eigen::Vector3d(-0.1, 0.3, 0.2));
  const std::vector<Eigen::Vector3d> source =
      Source(other, 1, target_from_source.Inverse(), 0.0, rng);
  IcpSummary summary;
  const geom::Sim3 result =
      PointToPlaneIcp(source, target, normals, tree,
                      Perturbed(target_from_source, 2.0, Eigen::Vector3d(0.04, 0.03, -0.03), 1.0),
                      IcpOptions(), &summary);
  EXPECT_TRUE(summary.converged) << summary.BriefReport();
  EXPECT_EQ(result.scale, 1.5);  // kept
  EXPECT_LT(geom::AngleBetween(result.rotation, target_from_source.rotation), 2e-3);
  EXPECT_LT((result.translation - target_from_source.translation).norm(), 2e-3);
  EXPECT_LT(summary.final_rms, 1e-3);
}

// Two scans of the corner, each seeing part of it in its own frame, and a third far away: aligned
// to one another from a start 3 cm and 0.5 degrees off, the two agree with their true relative
// pose; the third, meeting no point of theirs, stays where it started.
TEST(AlignScansToEachOther, RecoversTheRelativePoseAndLeavesALoneScan) {
  std::mt19937 rng(11);
  const std::vector<Eigen::Vector3d> world = Surface(0.02, 1.0, rng);
  // SfM-like poses: the world is the SfM frame, 0.98 units to the scans' metre.
  const std::vector<geom::Sim3> truth = {
      geom::Sim3(0.98, Eigen::Quaterniond(Eigen::AngleAxisd(0.3, Eigen::Vector3d::UnitZ())),
                 Eigen::Vector3d(1.5, -1.0, 1.4)),
      geom::Sim3(0.98, Eigen::Quaterniond(Eigen::AngleAxisd(-1.2, Eigen::Vector3d::UnitZ())),
                 Eigen::Vector3d(-0.5, 2.5, 1.6)),
      geom::Sim3(0.98, Eigen::Quaterniond::Identity(), Eigen::Vector3d(100, 0, 0))};
  std::vector<std::vector<Eigen::Vector3f>> points(3), normals(3);
  for (const Eigen::Vector3d& p : world) {
    if (p.x() < 1.5) points[0].push_back((truth[0].Inverse() * p).cast<float>());
    if (p.y() < 1.5) points[1].push_back((truth[1].Inverse() * p).cast<float>());
    points[2].push_back((truth[2].Inverse() * (p + Eigen::Vector3d(100, 0, 0))).cast<float>());
  }
  for (int i = 0; i < 3; ++i) {
    const geom::KdTree tree{std::span<const Eigen::Vector3f>(points[i])};
    normals[i] = EstimateNormals(points[i], tree);
  }
  std::vector<geom::Sim3> start = truth;
  start[1] = geom::Sim3(1.0,
                        Eigen::Quaterniond(Eigen::AngleAxisd(
                            0.5 * kPi / 180, Eigen::Vector3d(1, 2, 3).normalized())),
                        Eigen::Vector3d(0.02, -0.02, 0.01)) *
             truth[1];
  const std::vector<geom::Sim3> aligned =
      AlignScansToEachOther(points, normals, start, 2, 5000, IcpOptions());
  ASSERT_EQ(aligned.size(), 3u);
  const geom::Sim3 true_a_from_b = truth[0].Inverse() * truth[1];
  const geom::Sim3 a_from_b = aligned[0].Inverse() * aligned[1];
  EXPECT_LT(geom::AngleBetween(a_from_b.rotation, true_a_from_b.rotation), 1e-3 * kPi / 180);
  EXPECT_LT((a_from_b.translation - true_a_from_b.translation).norm(), 1e-4);
  for (int i = 0; i < 3; ++i) EXPECT_EQ(aligned[i].scale, 0.98) << i;  // kept
  EXPECT_EQ(aligned[2].translation, start[2].translation);
  EXPECT_EQ(aligned[2].rotation.coeffs(), start[2].rotation.coeffs());
  // The start, for scale: 3 cm and 0.5 degrees off.
  const geom::Sim3 start_a_from_b = start[0].Inverse() * start[1];
  EXPECT_GT((start_a_from_b.translation - true_a_from_b.translation).norm(), 0.02);

  EXPECT_THROW(AlignScansToEachOther(points, normals, start, -1, 5000, IcpOptions()),
               std::invalid_argument);
  normals[1].pop_back();
  EXPECT_THROW(AlignScansToEachOther(points, normals, start, 2, 5000, IcpOptions()),
               std::invalid_argument);
}

TEST(Icp, RejectsBadOptionsAndMismatchedInputs) {
  IcpOptions options;
  options.trim_fraction = 0.0;
  EXPECT_THROW(options.Check(), std::invalid_argument);
  options = IcpOptions();
  options.max_distance = -1.0;
  EXPECT_THROW(options.Check(), std::invalid_argument);
  const std::vector<Eigen::Vector3f> target = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}};
  const geom::KdTree tree(target);
  const std::vector<Eigen::Vector3d> source = {{0, 0, 0}};
  const std::vector<Eigen::Vector3f> normals(2, Eigen::Vector3f::UnitZ());
  EXPECT_THROW(PointToPlaneIcp(source, target, normals, tree, geom::Sim3(), IcpOptions()),
               std::invalid_argument);
  // Too few pairs: the start comes back unchanged.
  IcpSummary summary;
  const geom::Sim3 start(1.0, Eigen::Quaterniond::Identity(), Eigen::Vector3d(0.01, 0, 0));
  const geom::Sim3 result = SimilarityIcp(source, target, tree, start, IcpOptions(), &summary);
  EXPECT_EQ(summary.iterations, 0);
  EXPECT_EQ(result.translation, start.translation);
}

}  // namespace
}  // namespace scanmerge::optimize
