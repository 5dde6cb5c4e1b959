#include "pipeline/match_stage.h"

#include <cmath>

#include <gtest/gtest.h>

namespace scanmerge::pipeline {
namespace {

// A 64 x 48 view 2 m to the side of the scan origin, looking along the scan's +Z, at a plane whose
// depth in the view rises along x: every pixel is real, with the depth of the plane at its centre
// and the index of the laser point there.
struct PlaneView {
  SynthView view;
  render::SplatOutput images;
  Eigen::Vector3d normal_in_cam = Eigen::Vector3d(0.2, 0.0, -1.0).normalized();
  double offset = 0.0;  // plane: normal . p + offset = 0 in the camera frame
};

PlaneView MakePlaneView() {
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
  for (int y = 0; y < 48; ++y) {
    for (int x = 0; x < 64; ++x) {
      const Eigen::Vector3d ray = p.view.camera.CamFromImg({x + 0.5, y + 0.5}).homogeneous();
      p.images.depth(x, y) = static_cast<float>(-p.offset / p.normal_in_cam.dot(ray));
      p.images.index(x, y) = y * 64 + x;
    }
  }
  return p;
}

double PlaneDistance(const PlaneView& p, const Eigen::Vector3d& point_in_scan) {
  return std::abs(p.normal_in_cam.dot(p.view.cam_from_scan * point_in_scan) + p.offset);
}

// The lifted point lies on the keypoint's own ray, on the surface: not at the pixel's centre.
TEST(SurfaceAtFeature, LiesOnTheKeypointsRayAndTheSurface) {
  const PlaneView p = MakePlaneView();
  for (const Eigen::Vector2d& xy : {Eigen::Vector2d(20.5, 10.5), Eigen::Vector2d(20.93, 10.07),
                                    Eigen::Vector2d(33.21, 30.66)}) {
    const Eigen::Vector3d point = SurfaceAtFeature(p.view, p.images, xy);
    const Eigen::Vector3d in_cam = p.view.cam_from_scan * point;
    EXPECT_LT((p.view.camera.ImgFromCam(in_cam) - xy).norm(), 1e-9) << xy.transpose();
    // 1 / depth is linear in the pixel, depth nearly so: bilinear interpolation is within 0.1 mm
    // of the plane here, where the depth changes by 5 cm a pixel.
    EXPECT_LT(PlaneDistance(p, point), 1e-4) << xy.transpose();
  }
  // The depth of the pixel alone, 0.43 px from the keypoint, is 2 cm off the plane.
  const Eigen::Vector2d xy(20.93, 10.07);
  const Eigen::Vector3d pixel_depth =
      p.view.cam_from_scan.Inverse() *
      (p.images.depth(20, 10) * p.view.camera.CamFromImg(xy).homogeneous());
  EXPECT_GT(PlaneDistance(p, pixel_depth), 0.01);
}

// Across a depth step, or next to a filled pixel, the keypoint takes its own pixel's depth.
TEST(SurfaceAtFeature, KeepsItsPixelsDepthAcrossAStepOrAFilledPixel) {
  for (const bool step : {true, false}) {
    PlaneView p = MakePlaneView();
    if (step) {
      p.images.depth(21, 11) = 1.5f * p.images.depth(21, 11);
    } else {
      p.images.mask(21, 11) = 0;
    }
    const Eigen::Vector2d xy(20.9, 10.9);  // pixel (20, 10); neighbours to (21, 11)
    const Eigen::Vector3d in_cam = p.view.cam_from_scan * SurfaceAtFeature(p.view, p.images, xy);
    EXPECT_NEAR(in_cam.z(), p.images.depth(20, 10), 1e-6);
    EXPECT_LT((p.view.camera.ImgFromCam(in_cam) - xy).norm(), 1e-9);
  }
}

// At the image border there are no four neighbours: the pixel's depth.
TEST(SurfaceAtFeature, UsesThePixelsDepthAtTheBorder) {
  const PlaneView p = MakePlaneView();
  const Eigen::Vector2d xy(0.2, 47.9);
  const Eigen::Vector3d in_cam = p.view.cam_from_scan * SurfaceAtFeature(p.view, p.images, xy);
  EXPECT_NEAR(in_cam.z(), p.images.depth(0, 47), 1e-6);
}

}  // namespace
}  // namespace scanmerge::pipeline
