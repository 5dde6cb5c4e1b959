// Rigid and similarity transforms named by their frames: `b_from_a` maps a point in frame a into
// frame b, x_b = R x_a + t (Rigid3) or x_b = s R x_a + t (Sim3). Rotations are unit Hamilton
// quaternions, stored and written (w, x, y, z) as COLMAP does.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>

namespace scanmerge::geom {

using Matrix3x4d = Eigen::Matrix<double, 3, 4>;

struct Rigid3 {
  Eigen::Quaterniond rotation = Eigen::Quaterniond::Identity();
  Eigen::Vector3d translation = Eigen::Vector3d::Zero();

  Rigid3() = default;
  Rigid3(const Eigen::Quaterniond& r, const Eigen::Vector3d& t)
      : rotation(r.normalized()), translation(t) {}

  Eigen::Vector3d operator*(const Eigen::Vector3d& x) const { return rotation * x + translation; }
  // (c_from_b * b_from_a) = c_from_a.
  Rigid3 operator*(const Rigid3& b_from_a) const;
  Rigid3 Inverse() const;

  Matrix3x4d ToMatrix3x4() const;
  Eigen::Matrix4d ToMatrix4() const;
  // The rotation block is projected onto SO(3), so slightly non-orthonormal input is accepted.
  static Rigid3 FromMatrix(const Eigen::Matrix4d& m);

  // A camera's centre in the world frame, for a `cam_from_world` pose.
  Eigen::Vector3d Origin() const { return Inverse().translation; }
};

// cam_from_world for a camera at `centre` whose image x (right), y (down) and z (forward) axes
// point along the given world directions (orthonormal, right-handed).
Rigid3 CamFromAxes(const Eigen::Vector3d& centre, const Eigen::Vector3d& right,
                   const Eigen::Vector3d& down, const Eigen::Vector3d& forward);
// cam_from_world for a camera at `centre` looking at `target`, image y (down) as close to -up as
// possible; for a view along `up` itself, world +Y is taken as up (so a nadir image has north at
// its top).
Rigid3 LookAt(const Eigen::Vector3d& centre, const Eigen::Vector3d& target,
              const Eigen::Vector3d& up = Eigen::Vector3d::UnitZ());

struct Sim3 {
  double scale = 1.0;
  Eigen::Quaterniond rotation = Eigen::Quaterniond::Identity();
  Eigen::Vector3d translation = Eigen::Vector3d::Zero();

  Sim3() = default;
  Sim3(double s, const Eigen::Quaterniond& r, const Eigen::Vector3d& t)
      : scale(s), rotation(r.normalized()), translation(t) {}
  explicit Sim3(const Rigid3& rigid) : rotation(rigid.rotation), translation(rigid.translation) {}

  Eigen::Vector3d operator*(const Eigen::Vector3d& x) const {
    return scale * (rotation * x) + translation;
  }
  Sim3 operator*(const Sim3& b_from_a) const;
  Sim3 Inverse() const;
  // The pose of a camera after the world moves by this similarity: cam_from_new = cam_from_old *
  // old_from_new.
  Rigid3 TransformPose(const Rigid3& cam_from_old) const;

  Matrix3x4d ToMatrix3x4() const;
  Eigen::Matrix4d ToMatrix4() const;
  // Scale from the cube root of det of the 3x3 block (must be > 0); rotation projected onto SO(3).
  static Sim3 FromMatrix(const Eigen::Matrix4d& m);
};

// The rotation nearest to m in the Frobenius norm (SVD, det = +1).
Eigen::Matrix3d NearestRotation(const Eigen::Matrix3d& m);

// Angle of the relative rotation between a and b, in radians, in [0, pi].
double AngleBetween(const Eigen::Quaterniond& a, const Eigen::Quaterniond& b);

}  // namespace scanmerge::geom
