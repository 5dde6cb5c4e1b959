#include "sim/sfm_error.h"

#include <cmath>
#include <random>
#include <stdexcept>

#include <Eigen/Geometry>

namespace scanmerge::sim {
namespace {

constexpr double kDeg = M_PI / 180.0;
constexpr int kWavesPerComponent = 3;

Eigen::Vector3d RandomUnit(std::mt19937_64& rng) {
  std::normal_distribution<double> n(0.0, 1.0);
  Eigen::Vector3d v;
  for (int k = 0; k < 3; ++k) v[k] = n(rng);  // in order: argument evaluation order is unspecified
  return v.normalized();
}

}  // namespace

void SfmErrorOptions::Check() const {
  if (!(scale_error >= 0 && scale_error < 0.5) || !(rotation_error_deg >= 0) ||
      !(translation_error >= 0) || !(drift_translation >= 0) || !(drift_rotation_deg >= 0) ||
      !(drift_wavelength > 0)) {
    throw std::invalid_argument("SfmErrorOptions: out of range");
  }
}

SfmError::SfmError(const SfmErrorOptions& options, const Eigen::Vector3d& anchor, double radius,
                   uint64_t seed)
    : options_(options), anchor_(anchor), radius_(std::max(radius, 1e-6)) {
  options.Check();
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> sign(-1.0, 1.0);
  const double s = 1.0 + (sign(rng) < 0 ? -1.0 : 1.0) * options.scale_error;
  const Eigen::Quaterniond r(Eigen::AngleAxisd(options.rotation_error_deg * kDeg, RandomUnit(rng)));
  const Eigen::Vector3d t = options.translation_error * RandomUnit(rng);
  sfm_from_world_ = geom::Sim3(s, r, t);
  std::uniform_real_distribution<double> phase(0.0, 2.0 * M_PI);
  for (int k = 0; k < 18; ++k) {
    // Mostly horizontal waves: drift follows the walk through the compound, not the height.
    Eigen::Vector3d dir = RandomUnit(rng);
    dir.z() *= 0.3;
    wave_.col(k) = 2.0 * M_PI / options.drift_wavelength * dir.normalized();
    phase_(k) = phase(rng);
  }
}

Eigen::Vector3d SfmError::Field(const Eigen::Vector3d& x, int component_offset) const {
  // Each component is a normalized sum of plane waves, in [-1, 1], scaled by distance from the
  // anchor.
  Eigen::Vector3d f;
  for (int c = 0; c < 3; ++c) {
    double sum = 0.0;
    for (int w = 0; w < kWavesPerComponent; ++w) {
      const int k = component_offset + c * kWavesPerComponent + w;
      sum += std::sin(wave_.col(k).dot(x - anchor_) + phase_(k));
    }
    f[c] = sum / kWavesPerComponent;
  }
  return f * ((x - anchor_).norm() / radius_);
}

geom::Rigid3 SfmError::DriftAt(const Eigen::Vector3d& centre) const {
  if (!options_.drift) return geom::Rigid3();
  const Eigen::Vector3d tau = options_.drift_translation * Field(centre, 0);
  const Eigen::Vector3d omega = options_.drift_rotation_deg * kDeg * Field(centre, 9);
  const double angle = omega.norm();
  const Eigen::Quaterniond r = angle > 0
                                   ? Eigen::Quaterniond(Eigen::AngleAxisd(angle, omega / angle))
                                   : Eigen::Quaterniond::Identity();
  // A rotation about the centre, then the translation: x -> r (x - c) + c + tau.
  return geom::Rigid3(r, centre + tau - r * centre);
}

geom::Rigid3 SfmError::SfmPose(const geom::Rigid3& cam_from_world) const {
  const Eigen::Vector3d centre = cam_from_world.Origin();
  // drifted_from_world moves the camera; its pose in the drifted world is cam_from_world *
  // world_from_drifted.
  const geom::Rigid3 cam_from_drifted = cam_from_world * DriftAt(centre).Inverse();
  return sfm_from_world_.TransformPose(cam_from_drifted);
}

Eigen::Vector3d SfmError::SfmFromWorld(const Eigen::Vector3d& x_world) const {
  return sfm_from_world_ * (DriftAt(x_world) * x_world);
}

nlohmann::json SfmError::ToJson() const {
  const auto& s = sfm_from_world_;
  return {{"sfm_from_world",
           {{"scale", s.scale},
            {"rotation_wxyz", {s.rotation.w(), s.rotation.x(), s.rotation.y(), s.rotation.z()}},
            {"translation", {s.translation.x(), s.translation.y(), s.translation.z()}}}},
          {"drift",
           {{"enabled", options_.drift},
            {"translation_at_radius_m", options_.drift_translation},
            {"rotation_at_radius_deg", options_.drift_rotation_deg},
            {"wavelength_m", options_.drift_wavelength},
            {"anchor", {anchor_.x(), anchor_.y(), anchor_.z()}},
            {"radius_m", radius_}}}};
}

}  // namespace scanmerge::sim
