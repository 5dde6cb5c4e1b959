#include "optimize/sim3_reprojection.h"

#include <cmath>
#include <random>
#include <stdexcept>
#include <vector>

#include <gtest/gtest.h>
#include <Eigen/Geometry>

namespace scanmerge::optimize {
namespace {

// A scan's points (a 16 m box about its origin) seen by cameras standing on a ring of `radius`
// about the scan origin (radius 0: every camera at the origin, as the images of one station),
// looking outwards in 8 directions. Observations are the true projections plus Gaussian noise;
// the first `outlier_ratio` of them are replaced by random pixels.
struct Scene {
  geom::Camera camera = geom::Camera::Pinhole(1, 640, 480, 500, 500, 320, 240);
  geom::Sim3 sfm_from_scan_true{
      0.98, Eigen::Quaterniond(Eigen::AngleAxisd(0.4, Eigen::Vector3d(0.2, -0.3, 1).normalized())),
      Eigen::Vector3d(12, -4, 1.5)};
  std::vector<Sim3Observation> observations;
  std::vector<bool> is_outlier;
};

Scene MakeScene(double radius, double noise_px, double outlier_ratio, uint32_t seed) {
  Scene scene;
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> coord(-8.0, 8.0);
  std::uniform_real_distribution<double> pixel(0.0, 480.0);
  std::normal_distribution<double> gauss(0.0, 1.0);
  for (int k = 0; k < 8; ++k) {
    const double yaw = k * M_PI / 4.0;
    // Camera frame: z forward along the yaw direction in the scan's horizontal plane, y down.
    const Eigen::Vector3d forward(std::cos(yaw), std::sin(yaw), 0.0);
    const Eigen::Vector3d down(0, 0, -1);
    Eigen::Matrix3d scan_from_cam;
    scan_from_cam.col(0) = down.cross(forward);
    scan_from_cam.col(1) = down;
    scan_from_cam.col(2) = forward;
    const Eigen::Vector3d centre_in_scan =
        radius * Eigen::Vector3d(std::sin(yaw), -std::cos(yaw), 0);
    // cam_from_sfm = cam_from_scan * scan_from_sfm, the scan frame mapped by the true similarity.
    const geom::Sim3& t = scene.sfm_from_scan_true;
    geom::Rigid3 cam_from_sfm;
    cam_from_sfm.rotation = Eigen::Quaterniond(scan_from_cam.transpose()) * t.rotation.conjugate();
    const Eigen::Vector3d centre_in_sfm = t * centre_in_scan;
    cam_from_sfm.translation = -(cam_from_sfm.rotation * centre_in_sfm);
    int added = 0;
    while (added < 40) {
      const Eigen::Vector3d x = centre_in_scan + 6.0 * forward +
                                Eigen::Vector3d(coord(rng), coord(rng), coord(rng)) * 0.5;
      const Eigen::Vector3d x_cam = cam_from_sfm * (t * x);
      if (x_cam.z() < 1.0) continue;
      const Eigen::Vector2d xy = scene.camera.ImgFromCam(x_cam);
      if (xy.x() < 0 || xy.y() < 0 || xy.x() > 640 || xy.y() > 480) continue;
      Sim3Observation o;
      o.camera = &scene.camera;
      o.cam_from_sfm = cam_from_sfm;
      o.xy = xy + noise_px * Eigen::Vector2d(gauss(rng), gauss(rng));
      o.point_in_scan = x;
      scene.observations.push_back(o);
      scene.is_outlier.push_back(false);
      ++added;
    }
  }
  const size_t num_outliers = static_cast<size_t>(
      std::lround(outlier_ratio * static_cast<double>(scene.observations.size())));
  for (size_t i = 0; i < num_outliers; ++i) {
    scene.observations[i].xy = Eigen::Vector2d(pixel(rng) * 4.0 / 3.0, pixel(rng));
    scene.is_outlier[i] = true;
  }
  return scene;
}

geom::Sim3 Perturbed(const geom::Sim3& truth, double angle_deg, double offset, double scale) {
  geom::Sim3 start = truth;
  start.rotation = Eigen::Quaterniond(Eigen::AngleAxisd(angle_deg * M_PI / 180.0,
                                                        Eigen::Vector3d(1, 1, 0.3).normalized())) *
                   truth.rotation;
  start.translation += Eigen::Vector3d(offset, -offset, 0.5 * offset);
  start.scale *= scale;
  return start;
}

double AngleDeg(const geom::Sim3& a, const geom::Sim3& b) {
  return geom::AngleBetween(a.rotation, b.rotation) * 180.0 / M_PI;
}

TEST(RefineSim3ByReprojection, RecoversExactSimilarityFromCamerasOnARing) {
  const Scene scene = MakeScene(/*radius=*/3.0, /*noise_px=*/0.0, /*outlier_ratio=*/0.0, 1);
  Sim3ReprojectionOptions options;
  options.scale_prior_sigma = 1e3;  // no prior to speak of: the ring fixes the scale
  const Sim3ReprojectionResult result = RefineSim3ByReprojection(
      scene.observations, Perturbed(scene.sfm_from_scan_true, 3.0, 0.3, 1.05), options);
  ASSERT_TRUE(result.success()) << result.Summary();
  EXPECT_EQ(result.inliers.size(), scene.observations.size());
  EXPECT_LT(AngleDeg(result.sfm_from_scan, scene.sfm_from_scan_true), 1e-6);
  EXPECT_LT((result.sfm_from_scan.translation - scene.sfm_from_scan_true.translation).norm(), 1e-6);
  EXPECT_NEAR(result.sfm_from_scan.scale, scene.sfm_from_scan_true.scale, 1e-8);
  EXPECT_LT(result.residual_rms_px, 1e-6);
}

TEST(RefineSim3ByReprojection, RejectsOutliersAndRecoversUnderNoise) {
  const Scene scene = MakeScene(3.0, /*noise_px=*/0.7, /*outlier_ratio=*/0.35, 2);
  Sim3ReprojectionOptions options;
  options.scale_prior_sigma = 1e3;
  const Sim3ReprojectionResult result = RefineSim3ByReprojection(
      scene.observations, Perturbed(scene.sfm_from_scan_true, 4.0, 0.5, 0.95), options);
  ASSERT_TRUE(result.success()) << result.Summary();
  int outliers_kept = 0;
  for (int i : result.inliers) outliers_kept += scene.is_outlier[static_cast<size_t>(i)] ? 1 : 0;
  EXPECT_LE(outliers_kept, 3);  // a random pixel lands within 4 px of its true point now and then
  EXPECT_GE(result.inliers.size(), 195u);  // of 208 true observations (noise 0.7 px, cut at 4 px)
  EXPECT_LT(AngleDeg(result.sfm_from_scan, scene.sfm_from_scan_true), 0.02);
  EXPECT_LT((result.sfm_from_scan.translation - scene.sfm_from_scan_true.translation).norm(), 0.01);
  EXPECT_NEAR(result.sfm_from_scan.scale, scene.sfm_from_scan_true.scale, 0.003);
  EXPECT_NEAR(result.residual_rms_px, 0.7 * std::sqrt(2.0), 0.25);
  // The claimed uncertainty is small and consistent with what was achieved.
  EXPECT_LT(result.scale_stddev, 0.003);
  EXPECT_GT(result.scale_stddev, 0.0);
}

// All images from one centre: scaling the scan about that centre changes no projection, so the
// data do not fix the scale; the prior must, and the result says so.
TEST(RefineSim3ByReprojection, OneCentreLeavesTheScaleToThePrior) {
  const Scene scene = MakeScene(/*radius=*/0.0, 0.5, 0.0, 3);
  Sim3ReprojectionOptions options;
  options.scale_prior = scene.sfm_from_scan_true.scale;
  options.scale_prior_sigma = 0.002;
  const Sim3ReprojectionResult result = RefineSim3ByReprojection(
      scene.observations, Perturbed(scene.sfm_from_scan_true, 3.0, 0.3, 1.0), options);
  ASSERT_TRUE(result.success()) << result.Summary();
  EXPECT_GT(result.scale_stddev, 0.1);  // the data alone: unobservable
  EXPECT_LT(AngleDeg(result.sfm_from_scan, scene.sfm_from_scan_true), 0.02);
  EXPECT_LT((result.sfm_from_scan.translation - scene.sfm_from_scan_true.translation).norm(), 0.02);
  EXPECT_NEAR(result.sfm_from_scan.scale, scene.sfm_from_scan_true.scale, 0.004);

  // Holding the scale (sigma 0) gives the same pose.
  options.scale_prior_sigma = 0.0;
  const Sim3ReprojectionResult held = RefineSim3ByReprojection(
      scene.observations, Perturbed(scene.sfm_from_scan_true, 3.0, 0.3, 1.0), options);
  ASSERT_TRUE(held.success()) << held.Summary();
  EXPECT_DOUBLE_EQ(held.sfm_from_scan.scale, scene.sfm_from_scan_true.scale);
  EXPECT_LT((held.sfm_from_scan.translation - scene.sfm_from_scan_true.translation).norm(), 0.02);
}

TEST(RefineSim3ByReprojection, ReportsTooFewInliersFromAFarStart) {
  const Scene scene = MakeScene(3.0, 0.5, 0.0, 4);
  Sim3ReprojectionOptions options;
  options.inlier_thresholds_px = {8.0, 4.0};
  const Sim3ReprojectionResult result = RefineSim3ByReprojection(
      scene.observations, Perturbed(scene.sfm_from_scan_true, 40.0, 3.0, 1.0), options);
  EXPECT_EQ(result.status, Sim3ReprojectionStatus::kTooFewInliers) << result.Summary();
  EXPECT_FALSE(result.success());
}

TEST(RefineSim3ByReprojection, ChecksOptionsAndInput) {
  Sim3ReprojectionOptions options;
  options.inlier_thresholds_px = {4.0, 8.0};
  EXPECT_THROW(options.Check(), std::invalid_argument);
  options = {};
  options.inlier_thresholds_px = {};
  EXPECT_THROW(options.Check(), std::invalid_argument);
  options = {};
  options.min_inliers = 3;
  EXPECT_THROW(options.Check(), std::invalid_argument);
  options = {};
  options.scale_prior = 0.0;
  EXPECT_THROW(options.Check(), std::invalid_argument);

  Scene scene = MakeScene(3.0, 0.0, 0.0, 5);
  scene.observations[7].point_in_scan.x() = std::nan("");
  EXPECT_THROW(RefineSim3ByReprojection(scene.observations, scene.sfm_from_scan_true),
               std::invalid_argument);
  scene.observations[7].point_in_scan.x() = 0.0;
  scene.observations[3].camera = nullptr;
  EXPECT_THROW(RefineSim3ByReprojection(scene.observations, scene.sfm_from_scan_true),
               std::invalid_argument);
}

}  // namespace
}  // namespace scanmerge::optimize
