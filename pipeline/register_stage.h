// `scanmerge register`: the coarse registration of Sec. III-C. Per scan, the similarity
// sfm_from_scan {s_i, R_i, t_i} from its 3D-3D correspondences (matches/<scan>.json) by RANSAC over
// minimal samples of 3 with Umeyama's solver inside (optimize/ransac.h: 100 samples and a 0.1 m
// threshold as in the paper), refit on the inliers. A scan whose best model has too few inliers is
// left out, with the reason, rather than registered wrongly.
//
// Output: coarse/<scan>.json and coarse/summary.json (pipeline/correspondences.h), and under
// coarse/figures/ each registered scan's points projected into the captured image with the most
// inliers, blended over it.
#pragma once

#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "optimize/ransac.h"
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
  int figures_per_scan = 1;
  double figure_opacity = 0.6;

  static optimize::Sim3RansacOptions DefaultRansacOptions();
  // Throws std::invalid_argument for a value out of range (the RANSAC options' Check included).
  void Check() const;
  nlohmann::json ToJson() const;
};

// The registration of one scan from its matches (no files): status, transform, inliers split by
// kind (indices into matches.correspondences) and residuals; checked against the prior when one is
// given.
CoarseRegistration RegisterScan(
    const ScanMatches& matches, const RegisterStageOptions& options,
    const std::optional<geom::Rigid3>& sfm_from_scan_prior = std::nullopt);

struct RegisterStageSummary {
  StageOutcome outcome = StageOutcome::kRan;
  std::vector<CoarseRegistration> scans;
  // One line per scan: status, inliers of correspondences, scale, residuals or the reason.
  std::string Summary() const;
};

// Reads matches/ (and scans/, sparse/, images/ for the figures) and writes coarse/ through
// RunStage. Throws scanmerge::Error for a missing or malformed matches file.
RegisterStageSummary RunRegisterStage(const Workspace& workspace,
                                      const RegisterStageOptions& options, bool force);

}  // namespace scanmerge::pipeline
