#include "pipeline/register_stage.h"

#include <random>

#include <fmt/format.h>

#include <gtest/gtest.h>

#include "geom/colmap_io.h"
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
  options.figures_per_scan = 0;            // no sparse/ or images/ here,
  options.refine_by_reprojection = false;  // so RANSAC alone
  const RegisterStageSummary summary = RunRegisterStage(ws, options, false);
  EXPECT_FALSE(summary.shared_scale);
  ASSERT_EQ(summary.scans.size(), 2u);
  EXPECT_NE(summary.Summary().find("scan_b: left out"), std::string::npos) << summary.Summary();

  const CoarseRegistration a = ReadCoarseRegistration(ws.coarse() / "scan_a.json");
  EXPECT_EQ(a.status, CoarseStatus::kRegistered);
  EXPECT_EQ(a.inliers_ground.size() + a.inliers_aerial.size(), 40u);
  EXPECT_LT(geom::AngleBetween(a.sfm_from_scan.rotation, kSfmFromScan.rotation), 2e-3);
  const CoarseRegistration b = ReadCoarseRegistration(ws.coarse() / "scan_b.json");
  EXPECT_EQ(b.status, CoarseStatus::kLeftOut);
  const CoarseSummary read = ReadCoarseSummary(ws.coarse() / "summary.json");
  EXPECT_FALSE(read.shared_scale);
  const std::vector<CoarseSummaryEntry>& entries = read.scans;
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
  options.refine_by_reprojection = false;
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

// A scan seen by the captured images of an SfM model: cameras at `centres` (scan frame, metres)
// look out in 8 directions each; every correspondence is the true pixel of a laser point (plus
// noise) with its SfM side lifted with an error of `lift_error` m along the viewing ray, as the
// SfM mesh lifts it, and the first `outliers` are wrong matches anywhere in the image.
struct RefineScene {
  geom::Reconstruction model;
  ScanMatches matches;
};

RefineScene MakeRefineScene(const std::string& scan, const geom::Sim3& sfm_from_scan,
                            const std::vector<Eigen::Vector3d>& centres, double lift_error,
                            int outliers, uint64_t seed, uint32_t first_image_id = 1) {
  RefineScene scene;
  scene.model.cameras.Add(1, geom::Camera::Pinhole(1, 640, 480, 500, 500, 320, 240));
  const geom::Camera& camera = *scene.model.cameras.Find(1);
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> box(-3.0, 3.0), pixel(0.0, 480.0);
  std::normal_distribution<double> noise(0.0, 0.5), lift(0.0, lift_error);
  scene.matches.scan = scan;
  uint32_t id = first_image_id;
  for (const Eigen::Vector3d& centre : centres) {
    for (int k = 0; k < 8; ++k, ++id) {
      const double yaw = k * M_PI / 4.0;
      const Eigen::Vector3d forward(std::cos(yaw), std::sin(yaw), 0.0), down(0, 0, -1);
      Eigen::Matrix3d scan_from_cam;
      scan_from_cam << down.cross(forward), down, forward;
      geom::Image image;
      image.image_id = id;
      image.camera_id = 1;
      image.name = fmt::format("{}_{}.png", scan, id);
      image.cam_from_world.rotation =
          Eigen::Quaterniond(scan_from_cam.transpose()) * sfm_from_scan.rotation.conjugate();
      image.cam_from_world.translation =
          -(image.cam_from_world.rotation * (sfm_from_scan * centre));
      for (int n = 0; n < 12;) {
        const Eigen::Vector3d x =
            centre + 7.0 * forward + Eigen::Vector3d(box(rng), box(rng), box(rng));
        const Eigen::Vector3d x_sfm = sfm_from_scan * x;
        const Eigen::Vector3d x_cam = image.cam_from_world * x_sfm;
        const Eigen::Vector2d xy = camera.ImgFromCam(x_cam);
        if (xy.x() < 0 || xy.y() < 0 || xy.x() > 640 || xy.y() > 480) continue;
        Correspondence c;
        c.kind = CorrespondenceKind::kGround;
        c.view = "face_px";
        c.image_id = id;
        c.xy_captured = xy + Eigen::Vector2d(noise(rng), noise(rng));
        c.laser_index = static_cast<int64_t>(scene.matches.correspondences.size());
        c.point_in_scan = x;
        c.range = x.norm();
        const Eigen::Vector3d camera_centre = sfm_from_scan * centre;
        c.point_in_sfm = x_sfm + lift(rng) * (x_sfm - camera_centre).normalized();
        c.source = SfmPointSource::kMesh;
        scene.matches.correspondences.push_back(c);
        ++n;
      }
      scene.model.images.Add(id, image);
    }
  }
  for (int i = 0; i < outliers; ++i) {
    scene.matches.correspondences[static_cast<size_t>(i)].xy_captured =
        Eigen::Vector2d(pixel(rng) * 4.0 / 3.0, pixel(rng));
  }
  return scene;
}

double AngleDeg(const geom::Sim3& a, const geom::Sim3& b) {
  return geom::AngleBetween(a.rotation, b.rotation) * 180.0 / M_PI;
}

const std::vector<Eigen::Vector3d> kRing = {{0, 0, 0}, {3, 0, 0}, {0, 3, 0}, {-3, -1, 0.5}};

TEST(RefineScanRegistration, BeatsRansacOnBadlyLiftedCorrespondences) {
  // The SfM side is off by 0.3 m along the ray (sigma): RANSAC at 0.1 m finds a rough model, the
  // pixels give the true one.
  const RefineScene scene = MakeRefineScene("scan_a", kSfmFromScan, kRing, 0.3, 60, 7);
  RegisterStageOptions options;
  options.ransac.num_samples = 300;
  const CoarseRegistration ransac = RegisterScan(scene.matches, options);
  ASSERT_EQ(ransac.status, CoarseStatus::kRegistered) << ransac.reason;
  const CoarseRegistration refined =
      RefineScanRegistration(scene.matches, scene.model, ransac, std::nullopt, 1.0, 0.05, options);
  ASSERT_EQ(refined.status, CoarseStatus::kRegistered) << refined.reason;
  ASSERT_TRUE(refined.reprojection);
  EXPECT_EQ(refined.reprojection->start, "ransac");
  const double ransac_error = (ransac.sfm_from_scan.translation - kSfmFromScan.translation).norm();
  const double refined_error =
      (refined.sfm_from_scan.translation - kSfmFromScan.translation).norm();
  EXPECT_LT(refined_error, 0.01);
  EXPECT_LT(refined_error, 0.5 * ransac_error);
  EXPECT_LT(AngleDeg(refined.sfm_from_scan, kSfmFromScan), 0.05);
  EXPECT_NEAR(refined.sfm_from_scan.scale, kSfmFromScan.scale, 0.003);
  // The inliers are the 324 true matches, give or take a wrong one that lands near its point.
  const size_t inliers = refined.inliers_ground.size() + refined.inliers_aerial.size();
  EXPECT_GE(inliers, 318u);
  EXPECT_LE(inliers, 330u);
  EXPECT_EQ(static_cast<size_t>(refined.reprojection->inliers), inliers);
  EXPECT_LT(refined.reprojection->rms_px, 1.2);
  ASSERT_TRUE(refined.reprojection->scale_stddev);
  EXPECT_LT(*refined.reprojection->scale_stddev, 0.005);
  // RANSAC's own model is kept for comparison.
  ASSERT_TRUE(refined.ransac);
  EXPECT_EQ(refined.ransac->sfm_from_scan.translation, ransac.sfm_from_scan.translation);
}

TEST(RefineScanRegistration, StartsFromThePriorWhereRansacFindsNothing) {
  // Lifted 2 m off: no three correspondences agree within 0.1 m.
  const RefineScene scene = MakeRefineScene("scan_a", kSfmFromScan, kRing, 2.0, 0, 8);
  RegisterStageOptions options;
  options.ransac.min_inliers = 30;
  const CoarseRegistration ransac = RegisterScan(scene.matches, options);
  ASSERT_EQ(ransac.status, CoarseStatus::kLeftOut);
  const geom::Rigid3 prior(
      Eigen::Quaterniond(Eigen::AngleAxisd(0.05, Eigen::Vector3d::UnitZ())) * kSfmFromScan.rotation,
      kSfmFromScan.translation + Eigen::Vector3d(0.3, -0.2, 0.1));
  const CoarseRegistration refined =
      RefineScanRegistration(scene.matches, scene.model, ransac, prior, 1.0, 0.05, options);
  ASSERT_EQ(refined.status, CoarseStatus::kRegistered) << refined.reason;
  EXPECT_TRUE(refined.reason.empty());
  EXPECT_EQ(refined.reprojection->start, "prior");
  EXPECT_LT((refined.sfm_from_scan.translation - kSfmFromScan.translation).norm(), 0.01);
  EXPECT_LT(AngleDeg(refined.sfm_from_scan, kSfmFromScan), 0.05);

  // Without a prior, RANSAC's best model (8 inliers, too few to accept) is still a start that the
  // pixels can confirm; with neither there is nothing to refine and RANSAC's verdict stands.
  const CoarseRegistration from_ransac =
      RefineScanRegistration(scene.matches, scene.model, ransac, std::nullopt, 1.0, 0.05, options);
  EXPECT_EQ(from_ransac.reprojection->start, "ransac");
  CoarseRegistration nothing = ransac;
  nothing.ransac->inliers = 2;
  const CoarseRegistration alone =
      RefineScanRegistration(scene.matches, scene.model, nothing, std::nullopt, 1.0, 0.05, options);
  EXPECT_EQ(alone.status, CoarseStatus::kLeftOut);
  EXPECT_EQ(alone.reason, ransac.reason);
  EXPECT_FALSE(alone.reprojection);
}

TEST(RefineScanRegistration, AScanItsInliersCannotPlaceIsLeftOut) {
  // One image of one station, 12 pixels matched to 3 px (as a cube face's pixel spans 3 of a
  // ground image's): rays through one point fix the rotation but leave the scan free to slide.
  RefineScene scene = MakeRefineScene("scan_a", kSfmFromScan, {{0, 0, 0}}, 0.0, 0, 9);
  scene.matches.correspondences.resize(12);
  for (size_t i = 0; i < scene.matches.correspondences.size(); ++i) {
    scene.matches.correspondences[i].xy_captured +=
        Eigen::Vector2d(i % 2 ? 3.0 : -3.0, (i / 2) % 2 ? 3.0 : -3.0);
  }
  RegisterStageOptions options;
  const CoarseRegistration ransac = RegisterScan(scene.matches, options);
  const geom::Rigid3 prior(kSfmFromScan.rotation, kSfmFromScan.translation);
  const CoarseRegistration refined =
      RefineScanRegistration(scene.matches, scene.model, ransac, prior, 1.0, 0.05, options);
  EXPECT_EQ(refined.status, CoarseStatus::kLeftOut);
  EXPECT_NE(refined.reason.find("12 inliers fix its position to +- "), std::string::npos)
      << refined.reason;
  ASSERT_TRUE(refined.reprojection && refined.reprojection->position_stddev);
  EXPECT_GT(*refined.reprojection->position_stddev, options.max_position_stddev);

  EXPECT_NE(refined.reason.find("(at most 0.05 m and 0.5 deg)"), std::string::npos);
  // Each check alone: its rotation (0.55 deg) passes 0.6; its position fails 0.05 m, and the
  // reason names only the limit in force.
  options.max_position_stddev = 0.0;
  options.max_rotation_stddev_deg = 0.6;
  EXPECT_EQ(
      RefineScanRegistration(scene.matches, scene.model, ransac, prior, 1.0, 0.05, options).status,
      CoarseStatus::kRegistered);
  options.max_position_stddev = 0.05;
  options.max_rotation_stddev_deg = 0.0;
  const CoarseRegistration by_position =
      RefineScanRegistration(scene.matches, scene.model, ransac, prior, 1.0, 0.05, options);
  EXPECT_EQ(by_position.status, CoarseStatus::kLeftOut);
  EXPECT_NE(by_position.reason.find("(at most 0.05 m)"), std::string::npos) << by_position.reason;

  // Without the checks it is registered, with the same estimate and the same deviations.
  options.max_position_stddev = 0.0;
  options.max_rotation_stddev_deg = 0.0;
  const CoarseRegistration unchecked =
      RefineScanRegistration(scene.matches, scene.model, ransac, prior, 1.0, 0.05, options);
  EXPECT_EQ(unchecked.status, CoarseStatus::kRegistered) << unchecked.reason;
  EXPECT_EQ(unchecked.reprojection->position_stddev, refined.reprojection->position_stddev);

  // The four stations of the ring place the scan to millimetres; both deviations are written.
  const RefineScene ring = MakeRefineScene("scan_a", kSfmFromScan, kRing, 0.0, 0, 9);
  RegisterStageOptions defaults;
  const CoarseRegistration placed = RefineScanRegistration(
      ring.matches, ring.model, RegisterScan(ring.matches, defaults), prior, 1.0, 0.05, defaults);
  ASSERT_EQ(placed.status, CoarseStatus::kRegistered) << placed.reason;
  ASSERT_TRUE(placed.reprojection->position_stddev && placed.reprojection->rotation_stddev_deg);
  EXPECT_LT(*placed.reprojection->position_stddev, 0.005);
  EXPECT_LT(*placed.reprojection->rotation_stddev_deg, 0.05);
  testing::ScopedTempDir dir;
  WriteCoarseRegistration(dir.path() / "scan_a.json", placed);
  const CoarseRegistration read = ReadCoarseRegistration(dir.path() / "scan_a.json");
  EXPECT_EQ(read.reprojection->position_stddev, placed.reprojection->position_stddev);
  EXPECT_EQ(read.reprojection->rotation_stddev_deg, placed.reprojection->rotation_stddev_deg);
}

TEST(RegisterScans, ScansOfOneStationTakeTheSharedScale) {
  // scan_a is seen from four stations (its scale is observable), scan_b from one centre (not):
  // the second pass gives scan_b the scale that scan_a measured instead of the GPS prior's 1.
  const geom::Sim3 b_truth(kSfmFromScan.scale, kSfmFromScan.rotation,
                           kSfmFromScan.translation + Eigen::Vector3d(20, 0, 0));
  RefineScene a = MakeRefineScene("scan_a", kSfmFromScan, kRing, 0.3, 0, 9);
  const RefineScene b = MakeRefineScene("scan_b", b_truth, {{0, 0, 0}}, 0.3, 0, 10, 1000);
  for (const geom::Image& image : b.model.images) a.model.images.Add(image.image_id, image);
  RegisterStageOptions options;
  options.ransac.num_samples = 300;
  std::optional<SharedScale> shared;
  const std::vector<CoarseRegistration> out = RegisterScans(
      {a.matches, b.matches}, {std::nullopt, std::nullopt}, &a.model, options, &shared);
  ASSERT_EQ(out.size(), 2u);
  ASSERT_TRUE(shared);
  EXPECT_EQ(shared->scans, std::vector<std::string>{"scan_a"});
  EXPECT_NEAR(shared->value, kSfmFromScan.scale, 0.003);
  ASSERT_EQ(out[1].status, CoarseStatus::kRegistered) << out[1].reason;
  EXPECT_FALSE(out[1].reprojection->scale_stddev.has_value() &&
               *out[1].reprojection->scale_stddev < 0.05);  // its images do not fix it
  EXPECT_NEAR(out[1].sfm_from_scan.scale, shared->value, 0.002);
  EXPECT_EQ(out[1].reprojection->scale_prior, shared->value);
  EXPECT_LT((out[1].sfm_from_scan.translation - b_truth.translation).norm(), 0.02);

  // RANSAC alone: no shared scale, no refinement.
  options.refine_by_reprojection = false;
  shared.reset();
  const std::vector<CoarseRegistration> plain = RegisterScans(
      {a.matches, b.matches}, {std::nullopt, std::nullopt}, nullptr, options, &shared);
  EXPECT_FALSE(shared);
  EXPECT_FALSE(plain[0].reprojection);
}

TEST(RegisterScans, AScanThatDisagreesIsLeftOutOfTheSharedScale) {
  // Three scans seen from four stations each; scan_c's pixels fit a scale 30 % larger (as a few
  // wrong matches of a neighbouring station made one on the small world): formally as tight as
  // the others', it would drag their inverse-variance mean by 10 %. The shared scale is scan_a's
  // and scan_b's, and scan_c's second pass runs under it.
  const geom::Sim3 b_truth(kSfmFromScan.scale, kSfmFromScan.rotation,
                           kSfmFromScan.translation + Eigen::Vector3d(20, 0, 0));
  const geom::Sim3 c_fit(1.3 * kSfmFromScan.scale, kSfmFromScan.rotation,
                         kSfmFromScan.translation + Eigen::Vector3d(-20, 0, 0));
  RefineScene a = MakeRefineScene("scan_a", kSfmFromScan, kRing, 0.3, 0, 11);
  const RefineScene b = MakeRefineScene("scan_b", b_truth, kRing, 0.3, 0, 12, 1000);
  const RefineScene c = MakeRefineScene("scan_c", c_fit, kRing, 0.3, 0, 13, 2000);
  for (const RefineScene* other : {&b, &c}) {
    for (const geom::Image& image : other->model.images) a.model.images.Add(image.image_id, image);
  }
  RegisterStageOptions options;
  options.ransac.num_samples = 300;
  options.reprojection.scale_prior_sigma = 0.5;  // a loose prior: the pixels decide pass 1
  std::optional<SharedScale> shared;
  const std::vector<CoarseRegistration> out =
      RegisterScans({a.matches, b.matches, c.matches}, {std::nullopt, std::nullopt, std::nullopt},
                    &a.model, options, &shared);
  ASSERT_TRUE(shared);
  EXPECT_EQ(shared->scans, (std::vector<std::string>{"scan_a", "scan_b"}));
  EXPECT_NEAR(shared->value, kSfmFromScan.scale, 0.003);
  ASSERT_EQ(out[2].status, CoarseStatus::kRegistered) << out[2].reason;
  EXPECT_EQ(out[2].reprojection->scale_prior, shared->value);
}

TEST(RegisterStage, RefinesAgainstTheSparseModelAndNamesUnknownImages) {
  testing::ScopedTempDir dir;
  const Workspace ws(dir.path());
  WriteScan(ws, "scan_a");
  RefineScene scene = MakeRefineScene("scan_a", kSfmFromScan, kRing, 0.3, 20, 11);
  fs::create_directories(ws.matches());
  WriteScanMatches(ws.matches() / "scan_a.json", scene.matches);
  fs::create_directories(ws.sparse());
  geom::WriteColmapBinary(scene.model, ws.sparse().string());
  RegisterStageOptions options;
  options.figures_per_scan = 0;
  options.ransac.num_samples = 300;
  const RegisterStageSummary summary = RunRegisterStage(ws, options, false);
  ASSERT_TRUE(summary.shared_scale);
  EXPECT_NE(summary.Summary().find("shared scale"), std::string::npos) << summary.Summary();
  const CoarseRegistration a = ReadCoarseRegistration(ws.coarse() / "scan_a.json");
  ASSERT_EQ(a.status, CoarseStatus::kRegistered) << a.reason;
  ASSERT_TRUE(a.reprojection);
  ASSERT_TRUE(a.ransac);
  EXPECT_LT((a.sfm_from_scan.translation - kSfmFromScan.translation).norm(), 0.01);
  EXPECT_TRUE(ReadCoarseSummary(ws.coarse() / "summary.json").shared_scale);

  scene.matches.correspondences[5].image_id = 999;
  WriteScanMatches(ws.matches() / "scan_a.json", scene.matches);
  try {
    RunRegisterStage(ws, options, false);
    ADD_FAILURE();
  } catch (const Error& e) {
    EXPECT_EQ(e.file(), (ws.matches() / "scan_a.json").string());
    EXPECT_EQ(e.where(), "correspondences[5].image_id");
  }
}

}  // namespace
}  // namespace scanmerge::pipeline
