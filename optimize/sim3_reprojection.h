// Refines a scan's similarity sfm_from_scan by the reprojection of its matched laser points into
// the captured images, whose SfM poses are held: a multi-camera resection of the scan (7
// parameters).
//
// Why. The paper's coarse registration (optimize/ransac.h) needs each captured keypoint lifted to
// 3D, and that lift is the weak side: a keypoint with no SfM track point falls back to the SfM
// mesh, which is coarse where SfM points are sparse (tens of centimetres off on the synthetic
// world), while the 2D matches themselves are right to a pixel or two. Measured in the image,
// a correspondence says "pixel xy of camera j sees laser point x", which holds however poorly the
// pixel's depth is known, so refining from RANSAC's model (or from the scan's prior) on the
// reprojection errors gives the pose that the 2D matches and the SfM cameras support.
//
// Scale. Images taken from one centre C see a scan and the same scan scaled about C alike: with
// the camera centres close together the scale (and with it the depth) is barely observable. A
// log-normal prior on s, log(s / scale_prior) / scale_prior_sigma, keeps it where the caller knows
// it to be (1 for a GPS-scaled SfM, or the scale that the well-constrained scans share); the
// returned scale_stddev says how much the data alone determine it.
//
// Robustness. Inliers are chosen by a shrinking threshold (inlier_thresholds_px, widest first),
// refitting under a Huber loss at each width, so a start some degrees off converges and the final
// inliers are those within the last width.
#pragma once

#include <string>
#include <vector>

#include <Eigen/Core>

#include "geom/camera.h"
#include "geom/rigid3.h"

namespace scanmerge::optimize {

// Pixel `xy` of a camera (intrinsics `camera`, pose `cam_from_sfm`, both held) sees
// `point_in_scan`.
struct Sim3Observation {
  const geom::Camera* camera = nullptr;
  geom::Rigid3 cam_from_sfm;
  Eigen::Vector2d xy = Eigen::Vector2d::Zero();
  Eigen::Vector3d point_in_scan = Eigen::Vector3d::Zero();
};

struct Sim3ReprojectionOptions {
  // Residuals below the threshold count as inliers; one refit per threshold, widest first. The
  // widest lets a start half a metre off converge on a wall 2 m from the cameras; the last is the
  // inlier definition: 6 px, because a keypoint matched across domains (a splatted laser view
  // against a photo) lands 2-3 px from the true one at the median, against COLMAP's 4 px within
  // one domain.
  std::vector<double> inlier_thresholds_px = {256.0, 128.0, 64.0, 32.0, 16.0, 8.0, 6.0};
  // Refits per threshold: the inlier set is re-chosen after each, until it stops changing.
  int max_refits_per_threshold = 3;
  double huber_px = 2.0;  // Huber loss width on each reprojection error, pixels
  // The prior on the scale, see the header comment; sigma <= 0 holds the scale at scale_prior.
  double scale_prior = 1.0;
  double scale_prior_sigma = 0.05;
  // Fewest inliers of an accepted result (each gives 2 equations for the 7 parameters).
  int min_inliers = 10;
  int max_num_iterations = 50;  // Ceres iterations per refit

  // Throws std::invalid_argument for an empty or non-decreasing threshold list, a threshold,
  // Huber width or scale prior that is not finite and positive, a non-finite sigma, or counts < 1
  // (min_inliers < 4).
  void Check() const;
};

enum class Sim3ReprojectionStatus {
  kSuccess,
  kTooFewInliers,  // fewer than min_inliers within a threshold (the result is the last good refit)
  kNoConvergence,  // Ceres found no usable step from the start (every point behind its camera)
};

const char* ToString(Sim3ReprojectionStatus status);

struct Sim3ReprojectionResult {
  Sim3ReprojectionStatus status = Sim3ReprojectionStatus::kTooFewInliers;
  geom::Sim3 sfm_from_scan;         // the refined similarity (the start where nothing was refit)
  std::vector<int> inliers;         // indices into the observations, ascending
  double residual_rms_px = 0.0;     // over the inliers
  double residual_median_px = 0.0;  // same
  double scale_stddev = 0.0;  // of s from the data alone (the prior left out); inf if unobservable
  double rotation_stddev_deg =
      0.0;  // largest axis of the rotation's covariance, from the data and prior
  double translation_stddev = 0.0;  // largest axis of the translation's covariance, SfM units
  int num_refits = 0;

  bool success() const { return status == Sim3ReprojectionStatus::kSuccess; }
  // One line: status, inliers, residuals in pixels, scale and its deviation.
  std::string Summary() const;
};

// Refines `initial` (sfm_from_scan) on `observations`. Observations whose point lies behind its
// camera at a refit are outliers of that refit. Throws std::invalid_argument when the options fail
// Check(), an observation has no camera or an invalid one, or a number is not finite.
Sim3ReprojectionResult RefineSim3ByReprojection(const std::vector<Sim3Observation>& observations,
                                                const geom::Sim3& initial,
                                                const Sim3ReprojectionOptions& options = {});

}  // namespace scanmerge::optimize
