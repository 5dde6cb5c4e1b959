// How a simulated SfM result is wrong, the way real SfM is: a global similarity offset from the
// world (GPS-level: 1-3 % scale error, a small rotation, a translation) and a low-frequency drift
// of the poses that grows with the distance from where the reconstruction started. Both are smooth
// and seeded, and written to truth/ so that every later stage can be scored.
#pragma once

#include <cstdint>

#include <Eigen/Core>
#include <nlohmann/json.hpp>

#include "geom/rigid3.h"

namespace scanmerge::sim {

struct SfmErrorOptions {
  double scale_error = 0.02;        // |s - 1|; the sign is random
  double rotation_error_deg = 0.5;  // of the global similarity, about a random axis
  double translation_error = 0.5;   // m, of the global similarity
  // Drift at `drift_radius` from the anchor (it grows linearly with distance from it).
  double drift_translation = 0.05;  // m
  double drift_rotation_deg = 0.15;
  double drift_wavelength = 40.0;  // m; the field varies on this scale
  bool drift = true;
  void Check() const;
};

class SfmError {
 public:
  // `anchor` is where drift is zero (the first reconstructed station); `radius` the site's extent.
  SfmError(const SfmErrorOptions& options, const Eigen::Vector3d& anchor, double radius,
           uint64_t seed);

  // The global similarity: x_sfm = sfm_from_world * x_world for a point without drift.
  const geom::Sim3& sfm_from_world() const { return sfm_from_world_; }
  // The drift of a camera standing at `centre` (world frame): a small rigid motion about the
  // centre, applied to the world-frame pose before the global similarity.
  geom::Rigid3 DriftAt(const Eigen::Vector3d& centre) const;
  // The SfM pose (cam_from_sfm) of a camera with true pose cam_from_world.
  geom::Rigid3 SfmPose(const geom::Rigid3& cam_from_world) const;
  // Where a world point lands in the SfM frame under the drift field at that point (the map that
  // triangulation from drifted poses approximately follows).
  Eigen::Vector3d SfmFromWorld(const Eigen::Vector3d& x_world) const;

  nlohmann::json ToJson() const;

 private:
  Eigen::Vector3d Field(const Eigen::Vector3d& x, int component_offset) const;

  SfmErrorOptions options_;
  Eigen::Vector3d anchor_;
  double radius_;
  geom::Sim3 sfm_from_world_;
  // Three plane waves per output component: wave vectors, phases.
  Eigen::Matrix<double, 3, 18> wave_;
  Eigen::Matrix<double, 1, 18> phase_;
};

}  // namespace scanmerge::sim
