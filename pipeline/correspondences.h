// What `scanmerge match` and `scanmerge register` hand on (docs/workspace.md): the 2D-2D matches
// of each synthetic view against captured images with the 3D-3D correspondences lifted from them
// (matches/<scan>.json), and the coarse similarity of each scan (coarse/<scan>.json and
// coarse/summary.json). The readers check everything and name the file and the key.
#pragma once

#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "geom/rigid3.h"

namespace scanmerge::pipeline {

// One synthetic view matched against one captured image.
struct ViewImagePair {
  std::string view;   // "face_px", "aerial_0", ...
  std::string image;  // the captured image's name in the SfM model
  int64_t image_id = -1;
  int keypoints_synthetic = 0;  // SIFT keypoints kept in the view (after the edge and mask filters)
  int keypoints_captured = 0;   // SIFT keypoints in the captured image
  int raw = 0;                  // after the ratio test and the mutual check
  int verified = 0;             // after geometric verification
  int kept = 0;                 // lifted to a 3D-3D correspondence
};

enum class CorrespondenceKind { kGround, kAerial };
enum class SfmPointSource { kTrack, kMesh };

const char* CorrespondenceKindName(CorrespondenceKind kind);
const char* SfmPointSourceName(SfmPointSource source);

// A laser point and the SfM point seen at the same image feature.
struct Correspondence {
  CorrespondenceKind kind = CorrespondenceKind::kGround;
  std::string view;
  int64_t image_id = -1;
  Eigen::Vector2d xy_synthetic = Eigen::Vector2d::Zero();  // pixels, centre of top-left = 0.5
  Eigen::Vector2d xy_captured = Eigen::Vector2d::Zero();
  int64_t laser_index = -1;  // the laser point that won the feature's pixel (scan file order)
  // The laser surface at the feature's sub-pixel position, through the view's depth.
  Eigen::Vector3d point_in_scan = Eigen::Vector3d::Zero();
  Eigen::Vector3d point_in_sfm = Eigen::Vector3d::Zero();
  SfmPointSource source = SfmPointSource::kTrack;
  int64_t point3D_id = -1;  // the SfM track point (source kTrack), else -1
  double range = 0.0;       // metres from the scan origin
  // Metres one pixel of the synthetic view spans at the laser point (its depth in the view over
  // the focal length): how far off the match's laser point may be from the captured feature's.
  double footprint = 0.0;
};

struct ScanMatches {
  std::string scan;
  std::vector<ViewImagePair> pairs;
  std::vector<Correspondence> correspondences;
};

// matches/<scan>.json. Write throws scanmerge::Error for a non-finite number (nothing written).
void WriteScanMatches(const std::filesystem::path& path, const ScanMatches& matches);
// Throws scanmerge::Error naming the file and the key (for example
// "correspondences[12].point_in_sfm[2]") for anything missing, mistyped, non-finite or
// inconsistent (a negative count, a laser index < 0, a track source without a point3D_id).
ScanMatches ReadScanMatches(const std::filesystem::path& path);

enum class CoarseStatus { kRegistered, kLeftOut };

const char* CoarseStatusName(CoarseStatus status);

struct ResidualStats {
  double rms = 0.0;
  double median = 0.0;
  double max = 0.0;
};

// The paper's RANSAC + Umeyama model of a scan, kept beside a refined one for comparison.
struct RansacRegistration {
  std::string status;  // optimize::ToString(Sim3RansacStatus)
  geom::Sim3 sfm_from_scan;
  int inliers = 0;
  ResidualStats residuals;  // metres in the SfM frame, over its inliers
};

// The refinement of a scan's similarity by the reprojection of its laser points into the captured
// images (optimize/sim3_reprojection.h).
struct ReprojectionRegistration {
  std::string start;   // the hypothesis it started from: "ransac" or "prior"
  std::string status;  // optimize::ToString(Sim3ReprojectionStatus)
  int inliers = 0;
  double rms_px = 0.0;     // over its inliers
  double median_px = 0.0;  // same
  // How well the images alone fix the scale; absent (std::nullopt) when they do not at all.
  std::optional<double> scale_stddev;
  double scale_prior = 1.0;  // the prior it was refined under: log(s / prior) / sigma
  double scale_prior_sigma = 0.0;
  // How well the images and the scale prior fix the pose: the largest standard deviation of the
  // scan origin's position (metres) and of the rotation (degrees), from the residuals' own noise;
  // absent when a direction is not fixed at all.
  std::optional<double> position_stddev;
  std::optional<double> rotation_stddev_deg;
};

// The coarse registration of one scan. A left-out scan has a reason, and its transform and
// residuals are whatever the best hypothesis gave (identity when there was none).
struct CoarseRegistration {
  std::string scan;
  CoarseStatus status = CoarseStatus::kLeftOut;
  std::string reason;  // why left out; empty when registered
  geom::Sim3 sfm_from_scan;
  int correspondences = 0;          // how many the matches offered
  std::vector<int> inliers_ground;  // indices into ScanMatches::correspondences
  std::vector<int> inliers_aerial;  // same
  ResidualStats residuals;          // metres in the SfM frame, over the inliers
  // How sfm_from_scan was found: RANSAC alone (inliers within its 3D threshold), or refined by
  // reprojection (inliers within its pixel threshold) from `ransac`'s model or the prior.
  std::optional<RansacRegistration> ransac;
  std::optional<ReprojectionRegistration> reprojection;
};

// The paper's RANSAC + Umeyama model of a scan, when its RANSAC succeeded; null otherwise (no
// "ransac" block, or a failed one).
const geom::Sim3* RansacModel(const CoarseRegistration& coarse);

// A scan's coarse pose, of the two that coarse/<scan>.json holds.
enum class CoarsePose {
  kRansac,   // the paper's coarse registration, RANSAC + Umeyama; the refined pose without one
  kRefined,  // sfm_from_scan, as the register stage settled on it (refined by reprojection)
};
const char* ToString(CoarsePose pose);
// "ransac" or "refined"; throws scanmerge::Error naming `flag` otherwise.
CoarsePose ParseCoarsePose(const std::string& text, const std::string& flag);
const geom::Sim3& PoseOf(const CoarseRegistration& coarse, CoarsePose pose);

// coarse/<scan>.json.
void WriteCoarseRegistration(const std::filesystem::path& path, const CoarseRegistration& coarse);
// Checks every key; inlier indices must lie in [0, correspondences) and appear once.
CoarseRegistration ReadCoarseRegistration(const std::filesystem::path& path);

struct CoarseSummaryEntry {
  std::string scan;
  CoarseStatus status = CoarseStatus::kLeftOut;
  std::string reason;
  int inliers = 0;
};

// The scale that the scans share (the SfM's metric scale), as the register stage estimated it
// from the scans whose images fix their own scale; with none, the GPS prior.
struct SharedScale {
  double value = 1.0;
  double stddev = 0.0;
  std::vector<std::string> scans;  // those it was estimated from; empty: the prior
};

struct CoarseSummary {
  std::vector<CoarseSummaryEntry> scans;
  std::optional<SharedScale> shared_scale;  // absent when registration was by RANSAC alone
};

// coarse/summary.json: {"format": "scanmerge-coarse-summary-1", "scans": [{"scan", "status",
// "reason", "inliers"}], "shared_scale": {"value", "stddev", "scans"} (optional)}.
void WriteCoarseSummary(const std::filesystem::path& path, const CoarseSummary& summary);
CoarseSummary ReadCoarseSummary(const std::filesystem::path& path);

}  // namespace scanmerge::pipeline
