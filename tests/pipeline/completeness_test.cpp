#include "pipeline/completeness.h"

#include <cmath>
#include <vector>

#include <gtest/gtest.h>

#include "geom/error.h"

namespace scanmerge::pipeline {
namespace {

// A regular grid on the plane z = 0 with `step` spacing, nx by ny points, starting at the origin.
std::vector<Eigen::Vector3f> Plane(int nx, int ny, float step) {
  std::vector<Eigen::Vector3f> points;
  for (int y = 0; y < ny; ++y) {
    for (int x = 0; x < nx; ++x) points.emplace_back(x * step, y * step, 0.0f);
  }
  return points;
}

constexpr double kTau = 0.05;

CloudDistancesOptions Options() {
  CloudDistancesOptions options;
  options.voxel_size = kTau / 2;
  return options;
}

TEST(VoxelDownsample, OnePointPerVoxelAtTheMean) {
  const std::vector<Eigen::Vector3f> points = {
      {0.1f, 0.1f, 0.1f}, {0.3f, 0.3f, 0.3f}, {1.5f, 0.2f, 0.2f}, {-0.5f, 0.5f, 0.5f}};
  const std::vector<Eigen::Vector3f> down = VoxelDownsample(points, 1.0);
  ASSERT_EQ(down.size(), 3u);
  EXPECT_TRUE(down[0].isApprox(Eigen::Vector3f(0.2f, 0.2f, 0.2f)));
  EXPECT_TRUE(down[1].isApprox(Eigen::Vector3f(1.5f, 0.2f, 0.2f)));
  // floor(-0.5) = -1: a voxel of its own, not shared with the cell at 0.
  EXPECT_TRUE(down[2].isApprox(Eigen::Vector3f(-0.5f, 0.5f, 0.5f)));
  EXPECT_THROW(VoxelDownsample(points, 0.0), Error);
  EXPECT_THROW(VoxelDownsample(points, std::nan("")), Error);
}

TEST(VoxelDownsample, DenseCloudThinnedToTheGrid) {
  // 1 cm spacing, 2.5 cm voxels: about (100 / 2.5)^2 cells.
  const std::vector<Eigen::Vector3f> dense = Plane(100, 100, 0.01f);
  const std::vector<Eigen::Vector3f> down = VoxelDownsample(dense, 0.025);
  EXPECT_GE(down.size(), 40u * 40u);
  EXPECT_LE(down.size(), 41u * 41u);
}

TEST(Completeness, IdenticalCloudsScoreOne) {
  const std::vector<Eigen::Vector3f> cloud = Plane(60, 40, 0.02f);
  const CloudDistances d = ComputeCloudDistances(cloud, cloud, Options());
  const PrecisionRecall s = ScoreAt(d, kTau);
  EXPECT_DOUBLE_EQ(s.precision, 1.0);
  EXPECT_DOUBLE_EQ(s.recall, 1.0);
  EXPECT_DOUBLE_EQ(s.fscore, 1.0);
  EXPECT_EQ(s.num_reconstruction, s.num_ground_truth);
  for (float distance : d.reconstruction_to_gt) EXPECT_EQ(distance, 0.0f);
}

TEST(Completeness, CloudShiftedByTwoTauScoresZero) {
  const std::vector<Eigen::Vector3f> gt = Plane(60, 40, 0.02f);
  std::vector<Eigen::Vector3f> shifted = gt;
  for (Eigen::Vector3f& p : shifted) p.z() += 2 * kTau;
  const CloudDistances d = ComputeCloudDistances(shifted, gt, Options());
  const PrecisionRecall s = ScoreAt(d, kTau);
  EXPECT_EQ(s.precision, 0.0);
  EXPECT_EQ(s.recall, 0.0);
  EXPECT_EQ(s.fscore, 0.0);
  // The same clouds pass at a threshold above the shift.
  const PrecisionRecall wide = ScoreAt(d, 2.5 * kTau);
  EXPECT_DOUBLE_EQ(wide.precision, 1.0);
  EXPECT_DOUBLE_EQ(wide.recall, 1.0);
}

TEST(Completeness, HalfMissingCloudHasRecallOneHalf) {
  // Two equal patches 1 m apart; the reconstruction has only the first.
  std::vector<Eigen::Vector3f> gt = Plane(50, 50, 0.01f);
  std::vector<Eigen::Vector3f> first = gt;
  for (const Eigen::Vector3f& p : first) gt.push_back(p + Eigen::Vector3f(1.5f, 0.0f, 0.0f));
  const CloudDistances d = ComputeCloudDistances(first, gt, Options());
  const PrecisionRecall s = ScoreAt(d, kTau);
  EXPECT_DOUBLE_EQ(s.precision, 1.0);
  EXPECT_DOUBLE_EQ(s.recall, 0.5);
  EXPECT_DOUBLE_EQ(s.fscore, 2 * 0.5 / 1.5);
  EXPECT_EQ(s.num_ground_truth, 2 * s.num_reconstruction);
}

TEST(Completeness, CutCloudIsFoundUpToTauFromTheCut) {
  // 1 m by 0.5 m, the reconstruction keeps x < 0.495 m: 20 of the 40 voxel columns (2.5 cm). A
  // threshold under one voxel finds exactly the kept half; τ = 5 cm also finds the first missing
  // column (2.5 cm from the cut) but not the third (7.5 cm).
  const std::vector<Eigen::Vector3f> gt = Plane(100, 50, 0.01f);
  std::vector<Eigen::Vector3f> half;
  for (const Eigen::Vector3f& p : gt) {
    if (p.x() < 0.495f) half.push_back(p);
  }
  const CloudDistances d = ComputeCloudDistances(half, gt, Options());
  const PrecisionRecall s = ScoreAt(d, 0.02);
  EXPECT_EQ(s.num_ground_truth, 40u * 20u);
  EXPECT_EQ(s.num_reconstruction, 20u * 20u);
  EXPECT_DOUBLE_EQ(s.precision, 1.0);
  EXPECT_DOUBLE_EQ(s.recall, 0.5);
  const double recall = ScoreAt(d, kTau).recall;
  EXPECT_GE(recall, 21.0 / 40.0);
  EXPECT_LE(recall, 22.0 / 40.0);
}

TEST(Completeness, RegionCropsBothClouds) {
  const std::vector<Eigen::Vector3f> gt = Plane(100, 50, 0.01f);
  std::vector<Eigen::Vector3f> half;
  for (const Eigen::Vector3f& p : gt) {
    if (p.x() < 0.495f) half.push_back(p);
  }
  const CloudDistances d = ComputeCloudDistances(half, gt, Options());
  std::vector<uint8_t> left(d.ground_truth.size()), right(d.ground_truth.size());
  for (size_t i = 0; i < d.ground_truth.size(); ++i) {
    left[i] = d.ground_truth[i].x() < 0.5f;
    right[i] = !left[i];
  }
  const PrecisionRecall l = ScoreAt(d, 0.02, &left);
  EXPECT_DOUBLE_EQ(l.recall, 1.0);
  EXPECT_DOUBLE_EQ(l.precision, 1.0);
  const PrecisionRecall r = ScoreAt(d, 0.02, &right);
  EXPECT_EQ(r.recall, 0.0);
  EXPECT_EQ(r.num_reconstruction, 0u);  // no reconstruction point is nearest to the right half
  EXPECT_EQ(r.fscore, 0.0);
  std::vector<uint8_t> wrong_size(3, 1);
  EXPECT_THROW(ScoreAt(d, 0.02, &wrong_size), Error);
}

TEST(Completeness, OutliersLowerPrecisionOnly) {
  const std::vector<Eigen::Vector3f> gt = Plane(40, 40, 0.025f);
  std::vector<Eigen::Vector3f> rec = gt;
  // One far point per four cells: precision 4/5, recall untouched.
  const size_t n = VoxelDownsample(gt, kTau / 2).size();
  for (size_t i = 0; i < n / 4; ++i) rec.emplace_back(10.0f + i * 0.1f, 5.0f, 5.0f);
  const CloudDistances d = ComputeCloudDistances(rec, gt, Options());
  const PrecisionRecall s = ScoreAt(d, kTau);
  EXPECT_DOUBLE_EQ(s.recall, 1.0);
  EXPECT_NEAR(s.precision, static_cast<double>(n) / (n + n / 4), 1e-12);
}

TEST(Completeness, EmptyReconstructionScoresZero) {
  const std::vector<Eigen::Vector3f> gt = Plane(10, 10, 0.05f);
  const CloudDistances d = ComputeCloudDistances({}, gt, Options());
  const PrecisionRecall s = ScoreAt(d, kTau);
  EXPECT_EQ(s.precision, 0.0);
  EXPECT_EQ(s.recall, 0.0);
  EXPECT_EQ(s.fscore, 0.0);
  for (float distance : d.gt_to_reconstruction) EXPECT_TRUE(std::isinf(distance));
}

TEST(Completeness, CurveIsMonotoneAndMatchesScoreAt) {
  const std::vector<Eigen::Vector3f> gt = Plane(60, 40, 0.02f);
  std::vector<Eigen::Vector3f> rec = gt;
  for (size_t i = 0; i < rec.size(); ++i) rec[i].z() += 0.0015f * static_cast<float>(i % 50);
  const CloudDistances d = ComputeCloudDistances(rec, gt, Options());
  const std::vector<double> taus = CurveThresholds(0.1, 20);
  ASSERT_EQ(taus.size(), 20u);
  EXPECT_DOUBLE_EQ(taus.front(), 0.005);
  EXPECT_DOUBLE_EQ(taus.back(), 0.1);
  const std::vector<PrecisionRecall> curve = ScoreCurve(d, taus);
  ASSERT_EQ(curve.size(), taus.size());
  for (size_t i = 1; i < curve.size(); ++i) {
    EXPECT_GE(curve[i].precision, curve[i - 1].precision);
    EXPECT_GE(curve[i].recall, curve[i - 1].recall);
  }
  EXPECT_DOUBLE_EQ(curve[9].fscore, ScoreAt(d, taus[9]).fscore);
  EXPECT_LT(curve.front().precision, 1.0);
  EXPECT_DOUBLE_EQ(curve.back().precision, 1.0);
}

TEST(Completeness, ThreadCountDoesNotChangeTheResult) {
  std::vector<Eigen::Vector3f> gt = Plane(120, 80, 0.01f);
  std::vector<Eigen::Vector3f> rec = gt;
  for (size_t i = 0; i < rec.size(); ++i) rec[i].z() += 0.001f * static_cast<float>(i % 37);
  CloudDistancesOptions one = Options();
  one.threads = 1;
  CloudDistancesOptions four = Options();
  four.threads = 4;
  const CloudDistances a = ComputeCloudDistances(rec, gt, one);
  const CloudDistances b = ComputeCloudDistances(rec, gt, four);
  EXPECT_EQ(a.reconstruction_to_gt, b.reconstruction_to_gt);
  EXPECT_EQ(a.gt_to_reconstruction, b.gt_to_reconstruction);
  EXPECT_EQ(a.reconstruction_nearest_gt, b.reconstruction_nearest_gt);
}

}  // namespace
}  // namespace scanmerge::pipeline
