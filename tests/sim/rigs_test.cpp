#include "sim/rigs.h"

#include <cmath>
#include <set>

#include <gtest/gtest.h>

namespace scanmerge::sim {
namespace {

TEST(Rigs, CameraFromLensMatchesTableOne) {
  // 35 mm on a 36 mm wide sensor at 5760 px: f = 5600 px.
  const geom::Camera ground = CameraFromLens(1, 5760, 3840, 35.0, 36.0);
  EXPECT_DOUBLE_EQ(ground.FocalX(), 5600.0);
  EXPECT_DOUBLE_EQ(ground.PrincipalX(), 2880.0);
  EXPECT_DOUBLE_EQ(ground.PrincipalY(), 1920.0);
}

TEST(Rigs, LookFromYawPitchAxes) {
  const Eigen::Vector3d centre(1, 2, 1.5);
  // Yaw 90 degrees looks along +Y; a point ahead projects onto the optical axis.
  const geom::Rigid3 cam_from_world = LookFromYawPitch(centre, M_PI / 2, 0.0);
  const Eigen::Vector3d ahead = cam_from_world * (centre + Eigen::Vector3d(0, 5, 0));
  EXPECT_NEAR((ahead - Eigen::Vector3d(0, 0, 5)).norm(), 0, 1e-12);
  // Image y points down: a point below the camera has positive y; x right: +X is to the right of
  // +Y.
  EXPECT_GT((cam_from_world * (centre + Eigen::Vector3d(0, 5, -1))).y(), 0);
  EXPECT_GT((cam_from_world * (centre + Eigen::Vector3d(1, 5, 0))).x(), 0);
  EXPECT_NEAR((cam_from_world.Origin() - centre).norm(), 0, 1e-12);
  // Pitch up: a point above the horizon ahead is on the optical axis.
  const geom::Rigid3 up = LookFromYawPitch(centre, 0.0, M_PI / 4);
  const Eigen::Vector3d p = up * (centre + Eigen::Vector3d(1, 0, 1));
  EXPECT_NEAR(p.x(), 0, 1e-12);
  EXPECT_NEAR(p.y(), 0, 1e-12);
}

TEST(Rigs, GroundStationHasFortyFiveDistinctViews) {
  GroundStation station;
  station.id = 7;
  station.floor_point = {3, 4, 0.2};
  const GroundRigOptions options;
  const auto views = GroundStationViews(station, CameraFromLens(1, 1152, 768, 35, 36), options);
  ASSERT_EQ(views.size(), 45u);
  std::set<std::string> names;
  for (const CapturedView& view : views) {
    names.insert(view.name);
    EXPECT_NEAR((view.cam_from_world.Origin() - Eigen::Vector3d(3, 4, 1.7)).norm(), 0, 1e-12);
    EXPECT_EQ(view.station, 7);
    EXPECT_FALSE(view.aerial);
  }
  EXPECT_EQ(names.size(), 45u);
  // Pitches span -40..40: the optical axis's elevation.
  double min_elev = 1e9, max_elev = -1e9;
  for (const CapturedView& view : views) {
    const Eigen::Vector3d axis =
        view.cam_from_world.rotation.conjugate() * Eigen::Vector3d::UnitZ();
    const double elev = std::asin(axis.z()) * 180 / M_PI;
    min_elev = std::min(min_elev, elev);
    max_elev = std::max(max_elev, elev);
  }
  EXPECT_NEAR(min_elev, -40, 1e-9);
  EXPECT_NEAR(max_elev, 40, 1e-9);
}

TEST(Rigs, AerialPathsCoverTheSite) {
  AerialRigOptions options;
  const geom::Camera camera = CameraFromLens(2, options.width, options.height, 24, 23.5);
  const Eigen::Vector2d lo(-20, -15), hi(20, 15);
  const auto views = AerialViews(lo, hi, 0.0, camera, options);
  int per_path[5] = {0, 0, 0, 0, 0};
  for (const CapturedView& view : views) {
    ASSERT_GE(view.flight_path, 0);
    ++per_path[view.flight_path];
    const Eigen::Vector3d axis =
        view.cam_from_world.rotation.conjugate() * Eigen::Vector3d::UnitZ();
    const double tilt = std::acos(-axis.z()) * 180 / M_PI;
    EXPECT_NEAR(tilt, view.flight_path == 0 ? 0.0 : 45.0, 1e-9);
    EXPECT_NEAR(view.cam_from_world.Origin().z(), options.altitude, 1e-9);
  }
  for (int p = 0; p < 5; ++p) EXPECT_GT(per_path[p], 1) << p;
  // Every site point is seen by some nadir image.
  for (double x = lo.x(); x <= hi.x(); x += 2.5) {
    for (double y = lo.y(); y <= hi.y(); y += 2.5) {
      bool seen = false;
      for (const CapturedView& view : views) {
        if (view.flight_path != 0) continue;
        const Eigen::Vector3d in_cam = view.cam_from_world * Eigen::Vector3d(x, y, 0);
        const Eigen::Vector2d px = camera.ImgFromCam(in_cam);
        seen |= in_cam.z() > 0 && px.x() >= 0 && px.x() <= camera.width && px.y() >= 0 &&
                px.y() <= camera.height;
      }
      EXPECT_TRUE(seen) << x << " " << y;
    }
  }
}

TEST(Rigs, OptionsCheck) {
  GroundRigOptions ground;
  ground.grid_spacing = 0;
  EXPECT_THROW(ground.Check(), std::invalid_argument);
  AerialRigOptions aerial;
  aerial.forward_overlap = 1.0;
  EXPECT_THROW(aerial.Check(), std::invalid_argument);
}

}  // namespace
}  // namespace scanmerge::sim
