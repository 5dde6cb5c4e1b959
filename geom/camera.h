// Camera models of COLMAP with its conventions: x right, y down, z forward; the centre of the
// top-left pixel is (0.5, 0.5). Parameter order and model ids are COLMAP's, so models read and
// write unchanged.
#pragma once

#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include <Eigen/Core>

namespace scanmerge::geom {

enum class CameraModel : int {
  kSimplePinhole = 0,  // f, cx, cy
  kPinhole = 1,        // fx, fy, cx, cy
  kSimpleRadial = 2,   // f, cx, cy, k
  kRadial = 3,         // f, cx, cy, k1, k2
  kOpenCV = 4,         // fx, fy, cx, cy, k1, k2, p1, p2
};

// COLMAP's name ("PINHOLE"), and back; ModelFromName returns false for an unknown name.
std::string_view ModelName(CameraModel model);
bool ModelFromName(std::string_view name, CameraModel* model);
bool ModelFromId(int id, CameraModel* model);
int NumParams(CameraModel model);
// The longest parameter list (OpenCV's), for fixed-size arrays in templated cost functions.
constexpr int kMaxCameraParams = 8;

// Distortion of normalized image coordinates (x/z, y/z), templated for Ceres jets.
template <typename T>
void Distort(CameraModel model, const T* params, const T& u, const T& v, T* du, T* dv);

// Pixel from a point in the camera frame; templated so that cost functions use the same code.
template <typename T>
void ImgFromCam(CameraModel model, const T* params, const T& x, const T& y, const T& z, T* px,
                T* py);

struct Camera {
  uint32_t camera_id = 0;
  CameraModel model = CameraModel::kPinhole;
  uint64_t width = 0;
  uint64_t height = 0;
  std::vector<double> params;

  static Camera Pinhole(uint32_t id, uint64_t width, uint64_t height, double fx, double fy,
                        double cx, double cy);

  double FocalX() const;
  double FocalY() const;
  double PrincipalX() const;
  double PrincipalY() const;
  bool HasDistortion() const;
  // True when the parameter count fits the model and every parameter is finite.
  bool IsValid() const;

  // Pixel of a point in the camera frame (z > 0 expected; the caller checks).
  Eigen::Vector2d ImgFromCam(const Eigen::Vector3d& point_in_cam) const;
  // Normalized, undistorted coordinates (x/z, y/z) of a pixel; distortion is inverted by iteration.
  Eigen::Vector2d CamFromImg(const Eigen::Vector2d& pixel) const;
  // Unit viewing ray of a pixel in the camera frame.
  Eigen::Vector3d RayFromImg(const Eigen::Vector2d& pixel) const;
  Eigen::Matrix3d CalibrationMatrix() const;
};

// ---- implementation of the templates ----

template <typename T>
void Distort(CameraModel model, const T* params, const T& u, const T& v, T* du, T* dv) {
  const T u2 = u * u, v2 = v * v, uv = u * v, r2 = u2 + v2;
  switch (model) {
    case CameraModel::kSimplePinhole:
    case CameraModel::kPinhole:
      *du = T(0);
      *dv = T(0);
      return;
    case CameraModel::kSimpleRadial: {
      const T radial = params[3] * r2;
      *du = u * radial;
      *dv = v * radial;
      return;
    }
    case CameraModel::kRadial: {
      const T radial = params[3] * r2 + params[4] * r2 * r2;
      *du = u * radial;
      *dv = v * radial;
      return;
    }
    case CameraModel::kOpenCV: {
      const T k1 = params[4], k2 = params[5], p1 = params[6], p2 = params[7];
      const T radial = k1 * r2 + k2 * r2 * r2;
      *du = u * radial + T(2) * p1 * uv + p2 * (r2 + T(2) * u2);
      *dv = v * radial + T(2) * p2 * uv + p1 * (r2 + T(2) * v2);
      return;
    }
  }
}

template <typename T>
void ImgFromCam(CameraModel model, const T* params, const T& x, const T& y, const T& z, T* px,
                T* py) {
  const T u = x / z, v = y / z;
  T du, dv;
  Distort(model, params, u, v, &du, &dv);
  switch (model) {
    case CameraModel::kSimplePinhole:
    case CameraModel::kSimpleRadial:
    case CameraModel::kRadial:
      *px = params[0] * (u + du) + params[1];
      *py = params[0] * (v + dv) + params[2];
      return;
    case CameraModel::kPinhole:
    case CameraModel::kOpenCV:
      *px = params[0] * (u + du) + params[2];
      *py = params[1] * (v + dv) + params[3];
      return;
  }
}

}  // namespace scanmerge::geom
