// `scanmerge register`: the coarse registration of Sec. III-C. Per scan, the similarity
// sfm_from_scan {s_i, R_i, t_i} from its 3D-3D correspondences (matches/<scan>.json) by RANSAC over
// minimal samples of 3 with Umeyama's solver inside (optimize/ransac.h: 100 samples and a 0.1 m
// threshold as in the paper), refit on the inliers.
//
// Then, by default, each model is refined by the reprojection of the matched laser points into the
// captured images (optimize/sim3_reprojection.h). The paper's 3D-3D pairs lift the captured
// keypoint through an SfM track point or, mostly, the SfM mesh, which is tens of centimetres off
// where SfM points are sparse; the 2D matches are good to a pixel or two. RANSAC's model, and the
// scan's prior where RANSAC finds none, are both refined and the one more pixels agree with wins.
// The scale is refined in two passes: first under the GPS prior (the SfM is GPS-scaled), then
// under the scale that the scans whose images fix their own scale share (coarse/summary.json's
// shared_scale), because images from one station leave a scan's scale, and with it its distance,
// to the prior. A scan with too few inliers, far from its prior, or placed by its inliers no
// better than max_position_stddev and max_rotation_stddev_deg, is left out with the reason.
//
// Output: coarse/<scan>.json and coarse/summary.json (pipeline/correspondences.h), and under
// coarse/figures/ each registered scan's points projected into the captured image with the most
// inliers, blended over it.
#pragma once

#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "geom/reconstruction.h"
#include "optimize/ransac.h"
#include "optimize/sim3_reprojection.h"
#include "pipeline/correspondences.h"
#include "pipeline/stage.h"
#include "pipeline/workspace.h"

namespace scanmerge::pipeline {

struct RegisterStageOptions {
  // The paper's values (100 samples, 0.1 m), fewest inliers 6, seed 0.
  optimize::Sim3RansacOptions ransac = DefaultRansacOptions();
  bool use_ground = true;  // correspondences from the cube faces
  bool use_aerial = true;  // from the aerial views
  // A registration farther than this from the scan's prior pose (scans/<name>.json: the field's
  // station and compass) is wrong matching, not a better pose: the scan is left out. Rotation in
  // degrees, the scan origin's offset in SfM units; <= 0 turns the check off.
  double max_prior_angle_deg = 30.0;
  double max_prior_distance = 3.0;
  // A refined registration whose inliers fix the scan origin's position (metres) or its rotation
  // (degrees) no better than this, one standard deviation along the worst direction, is left out;
  // <= 0 turns a check off. A scan needs centimetres to add to a merge whose pairs agree to 4 cm.
  double max_position_stddev = 0.05;
  double max_rotation_stddev_deg = 0.5;
  int figures_per_scan = 1;
  double figure_opacity = 0.6;
  // The refinement by reprojection (see above); false: the paper's RANSAC + Umeyama alone. Its
  // scale_prior and scale_prior_sigma are the first pass's prior (1 and 0.05: GPS-scaled SfM).
  bool refine_by_reprojection = true;
  optimize::Sim3ReprojectionOptions reprojection;
  // Scans whose images fix their scale to this relative deviation estimate the shared scale, those
  // of them whose scale lies within max(3 sigma, max_shared_scale_deviation) of the others'
  // weighted median (in log s).
  double max_shared_scale_stddev = 0.01;
  double max_shared_scale_deviation = 0.01;
  // The second pass's prior width about the shared scale, relative (at least the shared scale's
  // own deviation).
  double shared_scale_sigma = 0.005;

  static optimize::Sim3RansacOptions DefaultRansacOptions();
  // Throws std::invalid_argument for a value out of range (the RANSAC options' Check included).
  void Check() const;
  nlohmann::json ToJson() const;
};

// The paper's registration of one scan from its matches (no files): RANSAC + Umeyama; status,
// transform, inliers split by kind (indices into matches.correspondences) and residuals; checked
// against the prior when one is given.
CoarseRegistration RegisterScan(
    const ScanMatches& matches, const RegisterStageOptions& options,
    const std::optional<geom::Rigid3>& sfm_from_scan_prior = std::nullopt);

// Refines `ransac` (RegisterScan's result for the same matches) by reprojection into the images
// of `model`, starting from RANSAC's model and from the prior (at scale `scale_prior`), under the
// scale prior given; inliers become those within the last pixel threshold. Throws
// std::invalid_argument for a correspondence whose image or camera is not in the model.
CoarseRegistration RefineScanRegistration(const ScanMatches& matches,
                                          const geom::Reconstruction& model,
                                          const CoarseRegistration& ransac,
                                          const std::optional<geom::Rigid3>& sfm_from_scan_prior,
                                          double scale_prior, double scale_prior_sigma,
                                          const RegisterStageOptions& options);

// Every scan, in both passes (see the header comment); `model` may be null when
// options.refine_by_reprojection is false. `shared_scale` receives the shared scale when refined.
std::vector<CoarseRegistration> RegisterScans(
    const std::vector<ScanMatches>& matches,
    const std::vector<std::optional<geom::Rigid3>>& sfm_from_scan_priors,
    const geom::Reconstruction* model, const RegisterStageOptions& options,
    std::optional<SharedScale>* shared_scale);

struct RegisterStageSummary {
  StageOutcome outcome = StageOutcome::kRan;
  std::vector<CoarseRegistration> scans;
  std::optional<SharedScale> shared_scale;
  // One line per scan: status, inliers of correspondences, scale, residuals or the reason.
  std::string Summary() const;
};

// Reads matches/, scans/, sparse/ (and images/ for the figures) and writes coarse/ through
// RunStage. Throws scanmerge::Error for a missing or malformed matches file.
RegisterStageSummary RunRegisterStage(const Workspace& workspace,
                                      const RegisterStageOptions& options, bool force);

}  // namespace scanmerge::pipeline
