#include "sim/sfm_error.h"

#include <cmath>
#include <random>
#include <vector>

#include <gtest/gtest.h>

#include "geom/camera.h"

namespace scanmerge::sim {
namespace {

using Eigen::Vector3d;

constexpr double kDeg = M_PI / 180.0;

geom::Rigid3 RandomPose(std::mt19937_64& rng, double extent) {
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  const Eigen::Quaterniond q(u(rng), u(rng), u(rng), u(rng));
  const Vector3d centre(extent * u(rng), extent * u(rng), 0.1 * extent * u(rng));
  const geom::Rigid3 world_from_cam(q.normalized(), centre);
  return world_from_cam.Inverse();
}

SfmErrorOptions NoDrift() {
  SfmErrorOptions options;
  options.drift = false;
  return options;
}

TEST(SfmError, WithoutDriftThePoseIsTheSimilarityOnly) {
  const SfmError error(NoDrift(), Vector3d(1, 2, 0), 40.0, 3);
  std::mt19937_64 rng(1);
  for (int i = 0; i < 200; ++i) {
    const geom::Rigid3 cam_from_world = RandomPose(rng, 50.0);
    const geom::Rigid3 expected = error.sfm_from_world().TransformPose(cam_from_world);
    const geom::Rigid3 actual = error.SfmPose(cam_from_world);
    EXPECT_LT(geom::AngleBetween(actual.rotation, expected.rotation), 1e-12);
    EXPECT_LT((actual.translation - expected.translation).norm(), 1e-9);
    const geom::Rigid3 drift = error.DriftAt(cam_from_world.Origin());
    EXPECT_EQ(drift.translation, Vector3d::Zero());
    EXPECT_LT(geom::AngleBetween(drift.rotation, Eigen::Quaterniond::Identity()), 1e-15);
  }
}

TEST(SfmError, WithoutDriftSfmPointsProjectWhereTheTrueOnesDo) {
  const SfmError error(NoDrift(), Vector3d(-5, 0, 0), 40.0, 4);
  const geom::Camera camera = geom::Camera::Pinhole(1, 1152, 768, 1120.0, 1120.0, 576.0, 384.0);
  std::mt19937_64 rng(2);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  int checked = 0;
  for (int i = 0; i < 500; ++i) {
    const geom::Rigid3 cam_from_world = RandomPose(rng, 30.0);
    const Vector3d in_cam(4.0 * u(rng), 3.0 * u(rng), 6.0 + 5.0 * u(rng));
    const Vector3d x = cam_from_world.Inverse() * in_cam;
    const Vector3d x_sfm = error.SfmFromWorld(x);
    EXPECT_LT((x_sfm - error.sfm_from_world() * x).norm(), 1e-12 * (1.0 + x.norm()));
    const Eigen::Vector2d truth = camera.ImgFromCam(cam_from_world * x);
    const Eigen::Vector2d sfm = camera.ImgFromCam(error.SfmPose(cam_from_world) * x_sfm);
    ASSERT_LT((sfm - truth).norm(), 1e-7) << i;
    ++checked;
  }
  EXPECT_EQ(checked, 500);
}

TEST(SfmError, GlobalSimilarityHasTheConfiguredMagnitudes) {
  SfmErrorOptions options = NoDrift();
  options.scale_error = 0.025;
  options.rotation_error_deg = 0.7;
  options.translation_error = 0.4;
  int shrunk = 0, grown = 0;
  for (uint64_t seed = 0; seed < 64; ++seed) {
    const SfmError error(options, Vector3d::Zero(), 30.0, seed);
    const geom::Sim3& s = error.sfm_from_world();
    EXPECT_NEAR(std::abs(s.scale - 1.0), options.scale_error, 1e-15);
    EXPECT_NEAR(geom::AngleBetween(s.rotation, Eigen::Quaterniond::Identity()),
                options.rotation_error_deg * kDeg, 1e-12);
    EXPECT_NEAR(s.translation.norm(), options.translation_error, 1e-12);
    (s.scale < 1.0 ? shrunk : grown) += 1;
  }
  EXPECT_GT(shrunk, 10);  // the sign is random
  EXPECT_GT(grown, 10);
}

TEST(SfmError, DriftIsZeroAtTheAnchorAndGrowsWithDistance) {
  SfmErrorOptions options;  // drift on: 5 cm and 0.15 degrees at the radius
  const Vector3d anchor(3, -4, 1);
  const double radius = 40.0;
  const SfmError error(options, anchor, radius, 7);
  const geom::Rigid3 at_anchor = error.DriftAt(anchor);
  EXPECT_LT(at_anchor.translation.norm(), 1e-15);
  EXPECT_LT(geom::AngleBetween(at_anchor.rotation, Eigen::Quaterniond::Identity()), 1e-15);
  EXPECT_LT((error.SfmFromWorld(anchor) - error.sfm_from_world() * anchor).norm(), 1e-12);

  std::mt19937_64 rng(3);
  std::normal_distribution<double> normal(0.0, 1.0);
  std::vector<double> mean_shift;
  for (const double r : {5.0, 10.0, 20.0, 40.0}) {
    double sum = 0.0;
    const int n = 4000;
    for (int i = 0; i < n; ++i) {
      Vector3d dir(normal(rng), normal(rng), 0.2 * normal(rng));
      const Vector3d c = anchor + r * dir.normalized();
      const geom::Rigid3 drift = error.DriftAt(c);
      // A small rigid motion about the camera centre: the centre moves by the translation field
      // only.
      const Vector3d shift = drift * c - c;
      EXPECT_LE(shift.norm(), std::sqrt(3.0) * options.drift_translation * r / radius + 1e-12);
      EXPECT_LE(geom::AngleBetween(drift.rotation, Eigen::Quaterniond::Identity()),
                std::sqrt(3.0) * options.drift_rotation_deg * kDeg * r / radius + 1e-12);
      EXPECT_LT((error.SfmFromWorld(c) - error.sfm_from_world() * (c + shift)).norm(), 1e-9);
      sum += shift.norm();
    }
    mean_shift.push_back(sum / n);
  }
  // About linear growth: doubling the distance about doubles the mean shift (the field's own
  // variation over the 40 m wavelength keeps it from exactly 2).
  for (size_t k = 1; k < mean_shift.size(); ++k) {
    EXPECT_NEAR(mean_shift[k] / mean_shift[k - 1], 2.0, 0.6) << k;
  }
  // At the radius, the mean shift is of the configured size (0.7 of it: the RMS of three unit
  // sines).
  EXPECT_GT(mean_shift.back(), 0.5 * options.drift_translation);
  EXPECT_LT(mean_shift.back(), options.drift_translation);
}

TEST(SfmError, DriftedPoseIsTheDriftedCameraUnderTheSimilarity) {
  const SfmErrorOptions options;
  const SfmError error(options, Vector3d::Zero(), 40.0, 8);
  std::mt19937_64 rng(4);
  for (int i = 0; i < 100; ++i) {
    const geom::Rigid3 cam_from_world = RandomPose(rng, 40.0);
    const Vector3d c = cam_from_world.Origin();
    const geom::Rigid3 drift = error.DriftAt(c);
    const geom::Rigid3 sfm_pose = error.SfmPose(cam_from_world);
    // The centre lands where the drifted centre maps, and the camera turns by the drift rotation.
    EXPECT_LT((sfm_pose.Origin() - error.sfm_from_world() * (drift * c)).norm(), 1e-9);
    const Eigen::Quaterniond expected = cam_from_world.rotation * drift.rotation.conjugate() *
                                        error.sfm_from_world().rotation.conjugate();
    EXPECT_LT(geom::AngleBetween(sfm_pose.rotation, expected), 1e-12);
  }
}

TEST(SfmError, DriftIsSmooth) {
  const SfmErrorOptions options;
  const SfmError error(options, Vector3d::Zero(), 40.0, 9);
  // Over 10 cm the drift changes by far less than its size at the radius: a low-frequency field.
  for (int i = 0; i < 200; ++i) {
    const Vector3d c(0.2 * i - 20.0, 0.13 * i - 13.0, 1.0);
    const Vector3d d = Vector3d(0.1, 0.0, 0.0);
    const Vector3d a = error.DriftAt(c) * c - c, b = error.DriftAt(c + d) * (c + d) - (c + d);
    EXPECT_LT((a - b).norm(), 0.05 * options.drift_translation);
  }
}

TEST(SfmError, DeterministicForASeedAndWrittenToJson) {
  const SfmErrorOptions options;
  const SfmError a(options, Vector3d(1, 1, 0), 30.0, 11), b(options, Vector3d(1, 1, 0), 30.0, 11);
  const SfmError c(options, Vector3d(1, 1, 0), 30.0, 12);
  EXPECT_EQ(a.ToJson(), b.ToJson());
  EXPECT_NE(a.ToJson(), c.ToJson());
  const Vector3d x(12, -7, 2);
  EXPECT_EQ(a.SfmFromWorld(x), b.SfmFromWorld(x));
  const nlohmann::json j = a.ToJson();
  EXPECT_DOUBLE_EQ(j["sfm_from_world"]["scale"].get<double>(), a.sfm_from_world().scale);
  EXPECT_EQ(j["drift"]["enabled"].get<bool>(), true);
  EXPECT_DOUBLE_EQ(j["drift"]["radius_m"].get<double>(), 30.0);
}

TEST(SfmError, CheckRejectsBadOptions) {
  SfmErrorOptions options;
  options.scale_error = 0.6;
  EXPECT_THROW(SfmError(options, Vector3d::Zero(), 1.0, 1), std::invalid_argument);
  options = {};
  options.drift_wavelength = 0.0;
  EXPECT_THROW(SfmError(options, Vector3d::Zero(), 1.0, 1), std::invalid_argument);
  options = {};
  options.drift_translation = std::nan("");
  EXPECT_THROW(SfmError(options, Vector3d::Zero(), 1.0, 1), std::invalid_argument);
}

}  // namespace
}  // namespace scanmerge::sim
