#include "pipeline/register_stage.h"

#include <random>

#include <gtest/gtest.h>

#include "geom/error.h"
#include "geom/ply.h"
#include "test_util.h"

namespace scanmerge::pipeline {
namespace {

namespace fs = std::filesystem;

const geom::Sim3 kSfmFromScan(
    1.03, Eigen::Quaterniond(Eigen::AngleAxisd(0.7, Eigen::Vector3d(0.2, -0.3, 0.9).normalized())),
    Eigen::Vector3d(4.0, -2.0, 1.5));

// `inliers` correspondences that follow kSfmFromScan up to `noise` (m, per axis), then `outliers`
// whose SfM point is anywhere in the site; every third one is aerial. Points spread over 20 m.
ScanMatches SyntheticMatches(int inliers, int outliers, double noise, uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> site(-10.0, 10.0);
  std::normal_distribution<double> jitter(0.0, noise);
  ScanMatches m;
  m.scan = "scan_a";
  for (int i = 0; i < inliers + outliers; ++i) {
    Correspondence c;
    c.kind = i % 3 == 2 ? CorrespondenceKind::kAerial : CorrespondenceKind::kGround;
    c.view = c.kind == CorrespondenceKind::kAerial ? "aerial_0" : "face_px";
    c.image_id = 1 + i % 4;
    c.laser_index = i;
    c.point_in_scan = {site(rng), site(rng), 0.2 * site(rng)};
    c.range = c.point_in_scan.norm();
    if (i < inliers) {
      c.point_in_sfm =
          kSfmFromScan * c.point_in_scan + Eigen::Vector3d(jitter(rng), jitter(rng), jitter(rng));
    } else {
      c.point_in_sfm = Eigen::Vector3d(site(rng), site(rng), site(rng)) + kSfmFromScan.translation;
    }
    c.source = SfmPointSource::kMesh;
    m.correspondences.push_back(c);
  }
  return m;
}

TEST(RegisterScan, RecoversKnownSimilarityWith70PercentOutliers) {
  const ScanMatches m = SyntheticMatches(60, 140, 0.01, 11);
  RegisterStageOptions options;
  // 100 samples (the paper) find an all-inlier triple at w = 0.3 with probability 0.93; 300 make it
  // 0.9997, so that the test does not hang on the seed.
  options.ransac.num_samples = 300;
  const CoarseRegistration c = RegisterScan(m, options);
  ASSERT_EQ(c.status, CoarseStatus::kRegistered) << c.reason;
  EXPECT_TRUE(c.reason.empty());
  EXPECT_NEAR(c.sfm_from_scan.scale, kSfmFromScan.scale, 1e-3);
  EXPECT_LT(geom::AngleBetween(c.sfm_from_scan.rotation, kSfmFromScan.rotation), 1e-3);
  EXPECT_LT((c.sfm_from_scan.translation - kSfmFromScan.translation).norm(), 0.01);
  EXPECT_EQ(c.correspondences, 200);
  // Exactly the true inliers, split by kind: 1 in 3 is aerial.
  std::vector<int> all = c.inliers_ground;
  all.insert(all.end(), c.inliers_aerial.begin(), c.inliers_aerial.end());
  std::sort(all.begin(), all.end());
  ASSERT_EQ(all.size(), 60u);
  for (int i = 0; i < 60; ++i) EXPECT_EQ(all[static_cast<size_t>(i)], i);
  EXPECT_EQ(c.inliers_aerial.size(), 20u);
  for (int i : c.inliers_aerial) EXPECT_EQ(i % 3, 2);
  EXPECT_GT(c.residuals.rms, 0.005);
  EXPECT_LT(c.residuals.rms, 0.03);
  EXPECT_LE(c.residuals.median, c.residuals.max);
  EXPECT_LT(c.residuals.max, options.ransac.inlier_threshold);
}

TEST(RegisterScan, NoiseFreeInliersGiveTheSimilarityExactly) {
  const ScanMatches m = SyntheticMatches(30, 10, 0.0, 3);
  const CoarseRegistration c = RegisterScan(m, RegisterStageOptions());
  ASSERT_EQ(c.status, CoarseStatus::kRegistered);
  EXPECT_NEAR(c.sfm_from_scan.scale, kSfmFromScan.scale, 1e-9);
  EXPECT_LT(geom::AngleBetween(c.sfm_from_scan.rotation, kSfmFromScan.rotation), 1e-9);
  EXPECT_LT((c.sfm_from_scan.translation - kSfmFromScan.translation).norm(), 1e-9);
  EXPECT_LT(c.residuals.max, 1e-9);
}

TEST(RegisterScan, TooFewInliersIsLeftOutWithTheReason) {
  const ScanMatches m = SyntheticMatches(5, 40, 0.005, 5);
  const CoarseRegistration c = RegisterScan(m, RegisterStageOptions());  // min_inliers 6
  EXPECT_EQ(c.status, CoarseStatus::kLeftOut);
  EXPECT_NE(c.reason.find("too few inliers"), std::string::npos) << c.reason;
  EXPECT_NE(c.reason.find("at least 6"), std::string::npos) << c.reason;

  const CoarseRegistration none = RegisterScan(SyntheticMatches(2, 0, 0.0, 1), {});
  EXPECT_EQ(none.status, CoarseStatus::kLeftOut);
  EXPECT_NE(none.reason.find("too few correspondences"), std::string::npos) << none.reason;
  EXPECT_TRUE(none.inliers_ground.empty());
}

TEST(RegisterScan, KindsCanBeLeftOut) {
  const ScanMatches m = SyntheticMatches(30, 0, 0.0, 9);
  RegisterStageOptions options;
  options.use_ground = false;
  const CoarseRegistration c = RegisterScan(m, options);
  ASSERT_EQ(c.status, CoarseStatus::kRegistered);
  EXPECT_TRUE(c.inliers_ground.empty());
  EXPECT_EQ(c.inliers_aerial.size(), 10u);
  options.use_aerial = false;
  EXPECT_THROW(options.Check(), std::invalid_argument);
}

TEST(RegisterScan, ModelFarFromThePriorIsLeftOut) {
  const ScanMatches m = SyntheticMatches(30, 10, 0.0, 4);
  const geom::Rigid3 near(
      kSfmFromScan.rotation * Eigen::Quaterniond(Eigen::AngleAxisd(0.1, Eigen::Vector3d::UnitZ())),
      kSfmFromScan.translation + Eigen::Vector3d(1.0, 0.5, 0.0));
  EXPECT_EQ(RegisterScan(m, {}, near).status, CoarseStatus::kRegistered);
  const geom::Rigid3 turned(
      kSfmFromScan.rotation * Eigen::Quaterniond(Eigen::AngleAxisd(1.0, Eigen::Vector3d::UnitZ())),
      kSfmFromScan.translation);
  const CoarseRegistration c = RegisterScan(m, {}, turned);
  EXPECT_EQ(c.status, CoarseStatus::kLeftOut);
  EXPECT_NE(c.reason.find("57.3 deg"), std::string::npos) << c.reason;
  const geom::Rigid3 away(kSfmFromScan.rotation,
                          kSfmFromScan.translation + Eigen::Vector3d(0, 0, 4));
  EXPECT_EQ(RegisterScan(m, {}, away).status, CoarseStatus::kLeftOut);
  RegisterStageOptions unchecked;
  unchecked.max_prior_angle_deg = 0.0;
  unchecked.max_prior_distance = 0.0;
  EXPECT_EQ(RegisterScan(m, unchecked, turned).status, CoarseStatus::kRegistered);
}

void WriteScan(const Workspace& ws, const std::string& name) {
  fs::create_directories(ws.scans());
  geom::PointCloud cloud;
  for (int i = 0; i < 50; ++i) cloud.xyz.emplace_back(0.1f * i, 1.0f, 0.5f);
  geom::WritePly((ws.scans() / (name + ".ply")).string(), cloud);
}

TEST(RegisterStage, WritesEveryScanAndTheSummary) {
  testing::ScopedTempDir dir;
  const Workspace ws(dir.path());
  WriteScan(ws, "scan_a");
  WriteScan(ws, "scan_b");
  fs::create_directories(ws.matches());
  ScanMatches good = SyntheticMatches(40, 20, 0.01, 21);
  WriteScanMatches(ws.matches() / "scan_a.json", good);
  ScanMatches bad = SyntheticMatches(4, 30, 0.01, 22);
  bad.scan = "scan_b";
  WriteScanMatches(ws.matches() / "scan_b.json", bad);

  RegisterStageOptions options;
  options.figures_per_scan = 0;  // no sparse/ or images/ here
  const RegisterStageSummary summary = RunRegisterStage(ws, options, false);
  ASSERT_EQ(summary.scans.size(), 2u);
  EXPECT_NE(summary.Summary().find("scan_b: left out"), std::string::npos) << summary.Summary();

  const CoarseRegistration a = ReadCoarseRegistration(ws.coarse() / "scan_a.json");
  EXPECT_EQ(a.status, CoarseStatus::kRegistered);
  EXPECT_EQ(a.inliers_ground.size() + a.inliers_aerial.size(), 40u);
  EXPECT_LT(geom::AngleBetween(a.sfm_from_scan.rotation, kSfmFromScan.rotation), 2e-3);
  const CoarseRegistration b = ReadCoarseRegistration(ws.coarse() / "scan_b.json");
  EXPECT_EQ(b.status, CoarseStatus::kLeftOut);
  const std::vector<CoarseSummaryEntry> entries = ReadCoarseSummary(ws.coarse() / "summary.json");
  ASSERT_EQ(entries.size(), 2u);
  EXPECT_EQ(entries[0].scan, "scan_a");
  EXPECT_EQ(entries[0].status, CoarseStatus::kRegistered);
  EXPECT_EQ(entries[0].inliers, 40);
  EXPECT_EQ(entries[1].status, CoarseStatus::kLeftOut);
  EXPECT_EQ(entries[1].reason, b.reason);

  // Up to date: skipped; a changed parameter runs again.
  EXPECT_EQ(RunRegisterStage(ws, options, false).outcome, StageOutcome::kSkipped);
  options.ransac.min_inliers = 3;
  EXPECT_EQ(RunRegisterStage(ws, options, false).outcome, StageOutcome::kRan);
}

TEST(RegisterStage, MissingOrWrongMatchesAreNamedErrors) {
  testing::ScopedTempDir dir;
  const Workspace ws(dir.path());
  WriteScan(ws, "scan_a");
  RegisterStageOptions options;
  options.figures_per_scan = 0;
  try {
    RunRegisterStage(ws, options, false);
    ADD_FAILURE();
  } catch (const Error& e) {
    EXPECT_EQ(e.file(), (ws.matches() / "scan_a.json").string());
  }
  fs::create_directories(ws.matches());
  ScanMatches other = SyntheticMatches(10, 0, 0.0, 1);
  other.scan = "scan_z";
  WriteScanMatches(ws.matches() / "scan_a.json", other);
  try {
    RunRegisterStage(ws, options, false);
    ADD_FAILURE();
  } catch (const Error& e) {
    EXPECT_EQ(e.where(), "scan");
  }
  EXPECT_FALSE(fs::exists(ws.coarse()));  // nothing half-written
}

}  // namespace
}  // namespace scanmerge::pipeline
