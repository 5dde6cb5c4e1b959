#include "geom/rigid3.h"

#include <cmath>
#include <stdexcept>

#include <Eigen/SVD>

namespace scanmerge::geom {

Rigid3 Rigid3::operator*(const Rigid3& b_from_a) const {
  return Rigid3(rotation * b_from_a.rotation, rotation * b_from_a.translation + translation);
}

Rigid3 Rigid3::Inverse() const {
  const Eigen::Quaterniond r_inv = rotation.conjugate();
  return Rigid3(r_inv, -(r_inv * translation));
}

Rigid3 CamFromAxes(const Eigen::Vector3d& centre, const Eigen::Vector3d& right,
                   const Eigen::Vector3d& down, const Eigen::Vector3d& forward) {
  Eigen::Matrix3d world_from_cam;
  world_from_cam << right, down, forward;
  const Eigen::Quaterniond r(world_from_cam.transpose());
  return Rigid3(r, -(r * centre));
}

Rigid3 LookAt(const Eigen::Vector3d& centre, const Eigen::Vector3d& target,
              const Eigen::Vector3d& up) {
  const Eigen::Vector3d forward = (target - centre).normalized();
  Eigen::Vector3d right = forward.cross(up);
  if (right.norm() < 1e-6) right = forward.cross(Eigen::Vector3d::UnitY());
  right.normalize();
  return CamFromAxes(centre, right, forward.cross(right), forward);
}

Matrix3x4d Rigid3::ToMatrix3x4() const {
  Matrix3x4d m;
  m.leftCols<3>() = rotation.toRotationMatrix();
  m.col(3) = translation;
  return m;
}

Eigen::Matrix4d Rigid3::ToMatrix4() const {
  Eigen::Matrix4d m = Eigen::Matrix4d::Identity();
  m.topRows<3>() = ToMatrix3x4();
  return m;
}

Rigid3 Rigid3::FromMatrix(const Eigen::Matrix4d& m) {
  return Rigid3(Eigen::Quaterniond(NearestRotation(m.topLeftCorner<3, 3>())),
                m.topRightCorner<3, 1>());
}

Sim3 Sim3::operator*(const Sim3& b_from_a) const {
  return Sim3(scale * b_from_a.scale, rotation * b_from_a.rotation,
              scale * (rotation * b_from_a.translation) + translation);
}

Sim3 Sim3::Inverse() const {
  const Eigen::Quaterniond r_inv = rotation.conjugate();
  return Sim3(1.0 / scale, r_inv, -(r_inv * translation) / scale);
}

Rigid3 Sim3::TransformPose(const Rigid3& cam_from_old) const {
  // x_cam = R_c x_old + t_c and x_old = (new_from_old)^-1 x_new; a camera keeps its metric, so the
  // scale goes into the translation only: x_cam = R_c R^T (x_new - t) / s + t_c, scaled back by s.
  const Eigen::Quaterniond r = cam_from_old.rotation * rotation.conjugate();
  const Eigen::Vector3d t = scale * cam_from_old.translation - r * translation;
  return Rigid3(r, t);
}

Matrix3x4d Sim3::ToMatrix3x4() const {
  Matrix3x4d m;
  m.leftCols<3>() = scale * rotation.toRotationMatrix();
  m.col(3) = translation;
  return m;
}

Eigen::Matrix4d Sim3::ToMatrix4() const {
  Eigen::Matrix4d m = Eigen::Matrix4d::Identity();
  m.topRows<3>() = ToMatrix3x4();
  return m;
}

Sim3 Sim3::FromMatrix(const Eigen::Matrix4d& m) {
  const Eigen::Matrix3d a = m.topLeftCorner<3, 3>();
  const double det = a.determinant();
  if (!(det > 0.0) || !std::isfinite(det)) {
    throw std::invalid_argument("Sim3::FromMatrix: the 3x3 block has no positive determinant");
  }
  const double s = std::cbrt(det);
  return Sim3(s, Eigen::Quaterniond(NearestRotation(a / s)), m.topRightCorner<3, 1>());
}

Eigen::Matrix3d NearestRotation(const Eigen::Matrix3d& m) {
  const Eigen::JacobiSVD<Eigen::Matrix3d> svd(m, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Matrix3d d = Eigen::Matrix3d::Identity();
  d(2, 2) = (svd.matrixU() * svd.matrixV().transpose()).determinant() < 0 ? -1.0 : 1.0;
  return svd.matrixU() * d * svd.matrixV().transpose();
}

double AngleBetween(const Eigen::Quaterniond& a, const Eigen::Quaterniond& b) {
  return a.angularDistance(b);
}

}  // namespace scanmerge::geom
