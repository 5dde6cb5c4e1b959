#include "geom/camera.h"

#include <algorithm>
#include <array>
#include <cmath>

#include <Eigen/Geometry>
#include <Eigen/LU>

namespace scanmerge::geom {
namespace {

struct ModelInfo {
  CameraModel model;
  std::string_view name;
  int num_params;
};

constexpr std::array<ModelInfo, 5> kModels = {{
    {CameraModel::kSimplePinhole, "SIMPLE_PINHOLE", 3},
    {CameraModel::kPinhole, "PINHOLE", 4},
    {CameraModel::kSimpleRadial, "SIMPLE_RADIAL", 4},
    {CameraModel::kRadial, "RADIAL", 5},
    {CameraModel::kOpenCV, "OPENCV", 8},
}};

const ModelInfo& Info(CameraModel model) { return kModels[static_cast<int>(model)]; }

bool HasSingleFocal(CameraModel model) {
  return model == CameraModel::kSimplePinhole || model == CameraModel::kSimpleRadial ||
         model == CameraModel::kRadial;
}

}  // namespace

std::string_view ModelName(CameraModel model) { return Info(model).name; }

bool ModelFromName(std::string_view name, CameraModel* model) {
  for (const ModelInfo& info : kModels) {
    if (info.name == name) {
      *model = info.model;
      return true;
    }
  }
  return false;
}

bool ModelFromId(int id, CameraModel* model) {
  if (id < 0 || id >= static_cast<int>(kModels.size())) return false;
  *model = kModels[id].model;
  return true;
}

int NumParams(CameraModel model) { return Info(model).num_params; }

Camera Camera::Pinhole(uint32_t id, uint64_t width, uint64_t height, double fx, double fy,
                       double cx, double cy) {
  Camera camera;
  camera.camera_id = id;
  camera.model = CameraModel::kPinhole;
  camera.width = width;
  camera.height = height;
  camera.params = {fx, fy, cx, cy};
  return camera;
}

double Camera::FocalX() const { return params[0]; }
double Camera::FocalY() const { return HasSingleFocal(model) ? params[0] : params[1]; }
double Camera::PrincipalX() const { return HasSingleFocal(model) ? params[1] : params[2]; }
double Camera::PrincipalY() const { return HasSingleFocal(model) ? params[2] : params[3]; }

bool Camera::HasDistortion() const {
  return model != CameraModel::kSimplePinhole && model != CameraModel::kPinhole;
}

bool Camera::IsValid() const {
  if (static_cast<int>(params.size()) != NumParams(model)) return false;
  for (double p : params) {
    if (!std::isfinite(p)) return false;
  }
  return true;
}

Eigen::Vector2d Camera::ImgFromCam(const Eigen::Vector3d& point_in_cam) const {
  Eigen::Vector2d pixel;
  geom::ImgFromCam(model, params.data(), point_in_cam.x(), point_in_cam.y(), point_in_cam.z(),
                   &pixel.x(), &pixel.y());
  return pixel;
}

Eigen::Vector2d Camera::CamFromImg(const Eigen::Vector2d& pixel) const {
  const Eigen::Vector2d distorted((pixel.x() - PrincipalX()) / FocalX(),
                                  (pixel.y() - PrincipalY()) / FocalY());
  if (!HasDistortion()) return distorted;
  // Solve u + d(u) = distorted by Newton's method with a numeric Jacobian, as COLMAP does.
  Eigen::Vector2d u = distorted;
  for (int iter = 0; iter < 100; ++iter) {
    auto residual = [&](const Eigen::Vector2d& x) {
      Eigen::Vector2d d;
      Distort(model, params.data(), x.x(), x.y(), &d.x(), &d.y());
      return Eigen::Vector2d(x + d - distorted);
    };
    const Eigen::Vector2d r = residual(u);
    constexpr double kStep = 1e-7;
    Eigen::Matrix2d jacobian;
    for (int k = 0; k < 2; ++k) {
      Eigen::Vector2d h = Eigen::Vector2d::Zero();
      h[k] = kStep * std::max(1.0, std::abs(u[k]));
      jacobian.col(k) = (residual(u + h) - residual(u - h)) / (2.0 * h[k]);
    }
    const Eigen::Vector2d step = jacobian.partialPivLu().solve(r);
    u -= step;
    if (step.squaredNorm() < 1e-28) break;
  }
  return u;
}

Eigen::Vector3d Camera::RayFromImg(const Eigen::Vector2d& pixel) const {
  return CamFromImg(pixel).homogeneous().normalized();
}

Eigen::Matrix3d Camera::CalibrationMatrix() const {
  Eigen::Matrix3d k = Eigen::Matrix3d::Identity();
  k(0, 0) = FocalX();
  k(1, 1) = FocalY();
  k(0, 2) = PrincipalX();
  k(1, 2) = PrincipalY();
  return k;
}

}  // namespace scanmerge::geom
