#include "geom/camera.h"

#include <gtest/gtest.h>

namespace scanmerge::geom {
namespace {

Camera MakeCamera(CameraModel model) {
  Camera camera;
  camera.model = model;
  camera.width = 640;
  camera.height = 480;
  switch (model) {
    case CameraModel::kSimplePinhole:
      camera.params = {500, 320, 240};
      break;
    case CameraModel::kPinhole:
      camera.params = {500, 510, 320, 240};
      break;
    case CameraModel::kSimpleRadial:
      camera.params = {500, 320, 240, -0.1};
      break;
    case CameraModel::kRadial:
      camera.params = {500, 320, 240, -0.1, 0.02};
      break;
    case CameraModel::kOpenCV:
      camera.params = {500, 510, 320, 240, -0.1, 0.02, 0.001, -0.002};
      break;
  }
  return camera;
}

TEST(Camera, PinholeKnownAnswer) {
  const Camera camera = Camera::Pinhole(1, 640, 480, 500, 500, 320, 240);
  // The optical axis hits the principal point; a point at x/z = 0.1 lands 50 px right of it.
  EXPECT_NEAR((camera.ImgFromCam({0, 0, 3}) - Eigen::Vector2d(320, 240)).norm(), 0.0, 1e-12);
  EXPECT_NEAR((camera.ImgFromCam({0.2, -0.4, 2}) - Eigen::Vector2d(370, 140)).norm(), 0.0, 1e-12);
}

TEST(Camera, TopLeftPixelCentreConvention) {
  // COLMAP: the centre of the top-left pixel is (0.5, 0.5), so cx = width/2 is the image centre.
  const Camera camera = Camera::Pinhole(1, 4, 4, 2, 2, 2, 2);
  const Eigen::Vector3d ray = camera.RayFromImg({0.5, 0.5});
  EXPECT_LT(ray.x(), 0);
  EXPECT_LT(ray.y(), 0);
  EXPECT_NEAR(ray.x(), ray.y(), 1e-15);
  EXPECT_NEAR((camera.RayFromImg({2, 2}) - Eigen::Vector3d::UnitZ()).norm(), 0, 1e-15);
}

class CameraModels : public ::testing::TestWithParam<CameraModel> {};

TEST_P(CameraModels, ProjectUnprojectRoundTrip) {
  const Camera camera = MakeCamera(GetParam());
  ASSERT_TRUE(camera.IsValid());
  for (double x = -0.5; x <= 0.5; x += 0.125) {
    for (double y = -0.4; y <= 0.4; y += 0.1) {
      const Eigen::Vector2d pixel = camera.ImgFromCam({x, y, 1.0});
      const Eigen::Vector2d normalized = camera.CamFromImg(pixel);
      EXPECT_NEAR(normalized.x(), x, 1e-10) << ModelName(GetParam());
      EXPECT_NEAR(normalized.y(), y, 1e-10) << ModelName(GetParam());
    }
  }
}

TEST_P(CameraModels, NameAndIdRoundTrip) {
  CameraModel model;
  ASSERT_TRUE(ModelFromName(ModelName(GetParam()), &model));
  EXPECT_EQ(model, GetParam());
  ASSERT_TRUE(ModelFromId(static_cast<int>(GetParam()), &model));
  EXPECT_EQ(model, GetParam());
}

INSTANTIATE_TEST_SUITE_P(AllModels, CameraModels,
                         ::testing::Values(CameraModel::kSimplePinhole, CameraModel::kPinhole,
                                           CameraModel::kSimpleRadial, CameraModel::kRadial,
                                           CameraModel::kOpenCV));

TEST(Camera, OpenCVDistortionKnownAnswer) {
  // u = 0.1, v = 0.2: r2 = 0.05, radial = k1 r2 + k2 r2^2.
  const Camera camera = MakeCamera(CameraModel::kOpenCV);
  const double u = 0.1, v = 0.2, r2 = 0.05;
  const double radial = -0.1 * r2 + 0.02 * r2 * r2;
  const double du = u * radial + 2 * 0.001 * u * v + -0.002 * (r2 + 2 * u * u);
  const double dv = v * radial + 2 * -0.002 * u * v + 0.001 * (r2 + 2 * v * v);
  const Eigen::Vector2d pixel = camera.ImgFromCam({u, v, 1});
  EXPECT_NEAR(pixel.x(), 500 * (u + du) + 320, 1e-12);
  EXPECT_NEAR(pixel.y(), 510 * (v + dv) + 240, 1e-12);
}

TEST(Camera, ValidityAndUnknownNames) {
  Camera camera = MakeCamera(CameraModel::kRadial);
  camera.params.pop_back();
  EXPECT_FALSE(camera.IsValid());
  camera = MakeCamera(CameraModel::kPinhole);
  camera.params[0] = std::numeric_limits<double>::quiet_NaN();
  EXPECT_FALSE(camera.IsValid());
  CameraModel model;
  EXPECT_FALSE(ModelFromName("FISHEYE_FOO", &model));
  EXPECT_FALSE(ModelFromId(99, &model));
}

}  // namespace
}  // namespace scanmerge::geom
