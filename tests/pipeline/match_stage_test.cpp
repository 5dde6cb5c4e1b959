#include "pipeline/match_stage.h"

#include <cmath>
#include <vector>

#include <gtest/gtest.h>

namespace scanmerge::pipeline {
namespace {

// A 64 x 48 view 2 m to the side of the scan origin, looking along the scan's +Z, at a plane whose
// depth in the view rises along x: every pixel is real and won by the laser point of the plane at
// `winner_x` pixels right of its centre (a splatter keeps the nearest: on this slant, the left
// edge, winner_x = -0.5), with that point's depth and index.
struct PlaneView {
  SynthView view;
  render::SplatOutput images;
  std::vector<Eigen::Vector3f> points_in_scan;
  Eigen::Vector3d normal_in_cam = Eigen::Vector3d(0.2, 0.0, -1.0).normalized();
  double offset = 0.0;  // plane: normal . p + offset = 0 in the camera frame
};

PlaneView MakePlaneView(double winner_x = 0.0) {
  PlaneView p;
  p.view.name = "aerial_0";
  p.view.kind = SynthViewKind::kAerial;
  p.view.camera = geom::Camera::Pinhole(1, 64, 48, 40.0, 40.0, 32.0, 24.0);
  p.view.cam_from_scan = geom::Rigid3(Eigen::Quaterniond::Identity(), Eigen::Vector3d(-2, 0, 0));
  p.offset = -p.normal_in_cam.dot(Eigen::Vector3d(0, 0, 10));  // through (0, 0, 10)
  p.images.depth = render::Image<float>(64, 48, 0.0f);
  p.images.index = render::Image<int32_t>(64, 48, 0);
  p.images.mask = render::Image<uint8_t>(64, 48, 1);
  p.images.rgb = render::Image<geom::Rgb8>(64, 48, geom::Rgb8{0, 0, 0});
  const geom::Rigid3 scan_from_cam = p.view.cam_from_scan.Inverse();
  for (int y = 0; y < 48; ++y) {
    for (int x = 0; x < 64; ++x) {
      const Eigen::Vector3d ray =
          p.view.camera.CamFromImg({x + 0.5 + winner_x, y + 0.5}).homogeneous();
      const Eigen::Vector3d winner = (-p.offset / p.normal_in_cam.dot(ray)) * ray;
      p.images.depth(x, y) = static_cast<float>(winner.z());
      p.images.index(x, y) = static_cast<int32_t>(p.points_in_scan.size());
      p.points_in_scan.push_back((scan_from_cam * winner).cast<float>());
    }
  }
  return p;
}

double PlaneDistance(const PlaneView& p, const Eigen::Vector3d& point_in_scan) {
  return std::abs(p.normal_in_cam.dot(p.view.cam_from_scan * point_in_scan) + p.offset);
}

Eigen::Vector3d Lift(const PlaneView& p, const Eigen::Vector2d& xy) {
  return SurfaceAtFeature(p.view, p.images, p.points_in_scan, xy);
}

double ReprojectionError(const PlaneView& p, const Eigen::Vector3d& point_in_scan,
                         const Eigen::Vector2d& xy) {
  return (p.view.camera.ImgFromCam(p.view.cam_from_scan * point_in_scan) - xy).norm();
}

// The lifted point lies on the surface where the keypoint saw it: the image shows each winner's
// colour at its pixel's centre, so with the winners at their pixels' left edges (a slant) the
// pattern at xy is the surface's at xy - 0.5 px. Not at the pixel's centre, and not at the depth
// the splatter kept, which on a slant is its pixel's nearest.
TEST(SurfaceAtFeature, LiesOnTheSurfaceWhereTheKeypointSawIt) {
  for (const double winner_x : {0.0, -0.5, 0.3}) {
    const PlaneView p = MakePlaneView(winner_x);
    for (const Eigen::Vector2d& xy : {Eigen::Vector2d(20.5, 10.5), Eigen::Vector2d(20.93, 10.07),
                                      Eigen::Vector2d(33.21, 30.66)}) {
      const Eigen::Vector3d point = Lift(p, xy);
      EXPECT_LT(ReprojectionError(p, point, xy + Eigen::Vector2d(winner_x, 0.0)), 1e-6)
          << winner_x << " " << xy.transpose();
      EXPECT_LT(PlaneDistance(p, point), 1e-5) << winner_x << " " << xy.transpose();
    }
  }
  // The rendered depth at the keypoint, even interpolated, is 2 cm or more off the plane when the
  // winners sit at the pixels' near edges.
  const PlaneView p = MakePlaneView(-0.5);
  const Eigen::Vector2d xy(20.5, 10.5);  // a pixel centre: bilinear gives the pixel's own depth
  const Eigen::Vector3d at_pixel_depth =
      p.view.cam_from_scan.Inverse() *
      (p.images.depth(20, 10) * p.view.camera.CamFromImg(xy).homogeneous());
  EXPECT_GT(PlaneDistance(p, at_pixel_depth), 0.02);
}

// Neighbours across a depth step, and filled neighbours, are left out of the plane: the point
// still lies on its own surface.
TEST(SurfaceAtFeature, LeavesOutNeighboursAcrossAStepOrFilled) {
  for (const bool step : {true, false}) {
    PlaneView p = MakePlaneView(-0.5);
    for (int x = 19; x <= 21; ++x) {  // the row below the keypoint's pixel
      if (step) {
        p.images.depth(x, 11) *= 1.5f;
        p.points_in_scan[p.images.index(x, 11)] *= 1.5f;
      } else {
        p.images.mask(x, 11) = 0;
      }
    }
    const Eigen::Vector2d xy(20.7, 10.9);
    const Eigen::Vector3d point = Lift(p, xy);
    EXPECT_LT(ReprojectionError(p, point, xy + Eigen::Vector2d(-0.5, 0.0)), 1e-6);
    EXPECT_LT(PlaneDistance(p, point), 1e-5) << step;
  }
}

// With fewer than five pixels of its surface around it (here an image corner; in a scene, a thin
// part in front of a wall) the keypoint takes its pixel's depth.
TEST(SurfaceAtFeature, UsesThePixelsDepthWithFewNeighbours) {
  const PlaneView p = MakePlaneView(-0.5);
  const Eigen::Vector2d xy(0.2, 47.9);
  const Eigen::Vector3d in_cam = p.view.cam_from_scan * Lift(p, xy);
  EXPECT_NEAR(in_cam.z(), p.images.depth(0, 47), 1e-6);
  EXPECT_LT((p.view.camera.ImgFromCam(in_cam) - xy).norm(), 1e-9);
}

}  // namespace
}  // namespace scanmerge::pipeline
