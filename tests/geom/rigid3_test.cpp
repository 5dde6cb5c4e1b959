#include "geom/rigid3.h"

#include <cmath>
#include <random>

#include <gtest/gtest.h>

namespace scanmerge::geom {
namespace {

Eigen::Quaterniond RandomRotation(std::mt19937& rng) {
  std::normal_distribution<double> n(0.0, 1.0);
  return Eigen::Quaterniond(n(rng), n(rng), n(rng), n(rng)).normalized();
}

TEST(Rigid3, ApplyKnownAnswer) {
  // 90 degrees about z maps x to y; then translate.
  const Rigid3 b_from_a(Eigen::Quaterniond(Eigen::AngleAxisd(M_PI / 2, Eigen::Vector3d::UnitZ())),
                        Eigen::Vector3d(1, 2, 3));
  const Eigen::Vector3d x = b_from_a * Eigen::Vector3d(1, 0, 0);
  EXPECT_NEAR((x - Eigen::Vector3d(1, 3, 3)).norm(), 0.0, 1e-15);
}

TEST(Rigid3, ComposeAndInverse) {
  std::mt19937 rng(7);
  for (int trial = 0; trial < 20; ++trial) {
    const Rigid3 b_from_a(RandomRotation(rng), Eigen::Vector3d::Random());
    const Rigid3 c_from_b(RandomRotation(rng), Eigen::Vector3d::Random());
    const Eigen::Vector3d x = Eigen::Vector3d::Random();
    EXPECT_NEAR(((c_from_b * b_from_a) * x - c_from_b * (b_from_a * x)).norm(), 0.0, 1e-12);
    EXPECT_NEAR((b_from_a.Inverse() * (b_from_a * x) - x).norm(), 0.0, 1e-12);
    const Rigid3 back = Rigid3::FromMatrix(b_from_a.ToMatrix4());
    EXPECT_NEAR((back * x - b_from_a * x).norm(), 0.0, 1e-12);
  }
}

TEST(Rigid3, OriginIsCameraCentre) {
  // A camera at (0, 0, -5) looking down +z: the world origin is 5 m in front of it.
  const Rigid3 cam_from_world(Eigen::Quaterniond::Identity(), Eigen::Vector3d(0, 0, 5));
  EXPECT_NEAR((cam_from_world.Origin() - Eigen::Vector3d(0, 0, -5)).norm(), 0.0, 1e-15);
}

TEST(Sim3, ComposeInverseMatrix) {
  std::mt19937 rng(11);
  for (int trial = 0; trial < 20; ++trial) {
    const Sim3 b_from_a(0.5 + trial * 0.1, RandomRotation(rng), Eigen::Vector3d::Random());
    const Sim3 c_from_b(2.0, RandomRotation(rng), Eigen::Vector3d::Random());
    const Eigen::Vector3d x = Eigen::Vector3d::Random();
    EXPECT_NEAR(((c_from_b * b_from_a) * x - c_from_b * (b_from_a * x)).norm(), 0.0, 1e-12);
    EXPECT_NEAR((b_from_a.Inverse() * (b_from_a * x) - x).norm(), 0.0, 1e-12);
    const Sim3 back = Sim3::FromMatrix(b_from_a.ToMatrix4());
    EXPECT_NEAR(back.scale, b_from_a.scale, 1e-12);
    EXPECT_NEAR((back * x - b_from_a * x).norm(), 0.0, 1e-12);
  }
}

TEST(Sim3, FromMatrixRejectsReflection) {
  Eigen::Matrix4d m = Eigen::Matrix4d::Identity();
  m(0, 0) = -1.0;
  EXPECT_THROW(Sim3::FromMatrix(m), std::invalid_argument);
}

TEST(Sim3, TransformPoseKeepsProjections) {
  // Moving the world and the camera by the same similarity leaves every normalized projection
  // unchanged.
  std::mt19937 rng(3);
  const Rigid3 cam_from_old(RandomRotation(rng), Eigen::Vector3d(0.1, -0.2, 4.0));
  const Sim3 new_from_old(1.7, RandomRotation(rng), Eigen::Vector3d(3, -1, 2));
  const Rigid3 cam_from_new = new_from_old.TransformPose(cam_from_old);
  for (int i = 0; i < 10; ++i) {
    const Eigen::Vector3d x_old = Eigen::Vector3d::Random();
    const Eigen::Vector3d a = cam_from_old * x_old;
    const Eigen::Vector3d b = cam_from_new * (new_from_old * x_old);
    EXPECT_NEAR((a * new_from_old.scale - b).norm(), 0.0, 1e-12);
  }
}

TEST(Rotation, NearestRotationIsOrthonormal) {
  Eigen::Matrix3d m =
      Eigen::AngleAxisd(0.3, Eigen::Vector3d(1, 2, 3).normalized()).toRotationMatrix();
  m += 1e-3 * Eigen::Matrix3d::Random();
  const Eigen::Matrix3d r = NearestRotation(m);
  EXPECT_NEAR((r * r.transpose() - Eigen::Matrix3d::Identity()).norm(), 0.0, 1e-12);
  EXPECT_NEAR(r.determinant(), 1.0, 1e-12);
  EXPECT_NEAR(AngleBetween(Eigen::Quaterniond(r), Eigen::Quaterniond(r)), 0.0, 1e-12);
  EXPECT_NEAR(AngleBetween(Eigen::Quaterniond::Identity(),
                           Eigen::Quaterniond(Eigen::AngleAxisd(0.25, Eigen::Vector3d::UnitX()))),
              0.25, 1e-12);
}

}  // namespace
}  // namespace scanmerge::geom
