// `scanmerge merge`: the fine merging of Sec. III-C. It reads the SfM model (sparse/), the coarse
// registration of every scan (coarse/<scan>.json) and the correspondences it kept as inliers
// (matches/<scan>.json), and refines cameras, points, the one scale shared by all scans and each
// scan's rotation and translation by the generalized bundle adjustment (optimize/generalized_ba.h).
// It writes merged/ (docs/workspace.md): the refined model (binary and text), scans.json with each
// scan's sfm_from_scan and the SfM's metric scale, and report.json with the solver's summary.
//
// The baselines of the paper's Table comparison are computed from the same inputs and start: the
// coarse registration alone; the SfM points registered to each scan by similarity ICP (Knapitsch et
// al.); from the coarse poses, the scans aligned to one another by point-to-plane ICP, then the
// cameras and points refined with the scans held (Schöps et al.; their camera step is a dense
// photometric alignment, this one the merge's own bundle adjustment with the scans and their scales
// fixed).
//
// Each scan starts from its coarse registration (MergeOptions::start: the register stage's refined
// pose by default, or the paper's RANSAC + Umeyama model), while omega comes from Eq. cost at the
// paper's coarse registration (MergeOptions::omega_from). The shared scale starts at the
// inlier-weighted geometric mean of the start scales, and each scan is rescaled to it about the
// centroid of its inlier laser points, so that no scan starts off by its scale difference times its
// extent.
#pragma once

#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "geom/reconstruction.h"
#include "geom/rigid3.h"
#include "optimize/generalized_ba.h"
#include "optimize/icp.h"
#include "pipeline/correspondences.h"
#include "pipeline/stage.h"
#include "pipeline/workspace.h"

namespace scanmerge::pipeline {

struct MergeOptions {
  // Where each scan starts the solve: the best pose there is, since a RANSAC model from a handful
  // of inliers can lie in another basin (on the small world planned at t_c = 1/4, scan_0052's 10
  // inliers gave one the merge left 0.9 m and 4 deg off).
  CoarsePose start = CoarsePose::kRefined;
  // Where Eq. cost takes its initial costs when solver.omega < 0: as the paper, at its coarse
  // registration. At the refined poses the space terms already sit at their noise floor, and
  // omega comes out 20 times larger (13.1 against 0.67 on the small world).
  CoarsePose omega_from = CoarsePose::kRansac;
  // omega (< 0: by Eq. cost), the cost ratio, Huber's delta, sigmas and the Ceres settings.
  optimize::GeneralizedBaOptions solver;
  // The ICP baselines; distances in metres in the scan frame.
  optimize::IcpOptions icp;
  int normal_neighbors = 12;  // point-to-plane: neighbours per scan normal
  // Schöps et al.'s scan-to-scan alignment (optimize::AlignScansToEachOther): each scan
  // voxel-downsampled at this size (metres) for the targets and normals, at most this many of
  // those points as its ICP source, over this many rounds.
  double scan_icp_voxel = 0.05;
  int scan_icp_source_points = 20000;
  int scan_icp_rounds = 2;
  // A track correspondence ties its SfM point to the laser point (the paper's E_S between X_k and
  // the laser point) only when the point lies within this distance (SfM units) of it under the
  // coarse pose; otherwise, and by default (0: never), only its pixel is tied to the laser point,
  // as a mesh hit's is. The match stage finds a track point by proximity, the SfM feature within
  // 2 px of the matched keypoint, which was detected on the image brought to the synthetic view's
  // scale: a neighbouring feature, not the same one. On the small world the true surface points of
  // tied pairs lie 66 mm apart (median), 18 of 103 tracks are wrong matches, and with omega in the
  // hundreds the ties pulled the shared scale 0.2 % too large even with perfect matches (0.98209
  // for 0.98; untied 0.98024); untied, the SfM points near a scan end 17.3 mm from their true
  // places (median) instead of 20.1, on seed 2 27.3 instead of 46.9. A positive value suits
  // matches made on the SfM's own keypoints; 0.1 is the paper's RANSAC threshold.
  double max_track_distance = 0.0;

  // Throws scanmerge::Error (naming the option) when solver.Check() or icp.Check() fails,
  // normal_neighbors < 3, max_track_distance is negative or not finite, scan_icp_voxel is not
  // finite and > 0, scan_icp_source_points < 1 or scan_icp_rounds < 0.
  void Check() const;
  // Everything that changes the output, for the manifest.
  nlohmann::json ToJson() const;
};

struct MergedScan {
  std::string name;
  geom::Sim3 sfm_from_scan;  // x_sfm = s R x_scan + t
  int ground = 0;            // inlier correspondences used, by kind
  int aerial = 0;
  // RMS over the correspondences of the laser point's reprojection error in its captured image,
  // pixels, under the input cameras and the start pose (MergeOptions::start) and under the merged
  // ones (equal for the coarse baseline): how well the scan and the cameras agree, whatever the SfM
  // side of a match.
  double laser_rms_px_before = 0.0;
  double laser_rms_px_after = 0.0;
};

struct LeftOutScan {
  std::string name;
  std::string reason;
};

struct MergeResult {
  geom::Reconstruction reconstruction;  // refined (the SfM's own frame)
  std::vector<MergedScan> scans;        // registered scans, in name order
  std::vector<LeftOutScan> left_out;    // with register's reason
  // Registered scans without a RANSAC model, which take their refined pose where options ask for
  // kRansac, in name order.
  std::vector<std::string> without_ransac;
  // The unweighted initial costs Eq. cost took omega from, at options.omega_from's poses (those of
  // summary.initial when they are the start); zero when omega was given.
  optimize::GbaTermCosts omega_costs;
  // SfM units per metre: the shared s (baselines without one: the inlier-weighted geometric mean
  // of the per-scan scales).
  double scale = 1.0;
  // The SfM frame rescaled to metres about its origin: Sim3(1 / scale, I, 0).
  geom::Sim3 metric_from_sfm;
  optimize::GeneralizedBaSummary summary;  // default (zero iterations) for coarse and Knapitsch
};

// What the merge reads, loaded and checked once (the eval's omega sweep solves it many times).
struct MergeInputs {
  std::filesystem::path workspace;
  geom::Reconstruction model;
  struct Scan {
    std::string name;
    CoarseRegistration coarse;
    ScanMatches matches;  // empty for left-out scans
    std::filesystem::path points_path;
  };
  std::vector<Scan> scans;  // every scan of scans/, in name order
};

// Reads sparse/, scans/ (names only), coarse/ and matches/. Throws scanmerge::Error naming the file
// and key for a missing or malformed file, a coarse file naming an unknown scan (or another scan
// than its file name), a matches file that disagrees with its coarse file, a correspondence naming
// an image or point3D the model lacks, and when no scan is registered.
MergeInputs LoadMergeInputs(const Workspace& workspace);

// The fine merge; writes nothing and prints nothing unless options.solver.show_progress.
MergeResult ComputeMerge(const MergeInputs& inputs, const MergeOptions& options);
MergeResult ComputeMerge(const Workspace& workspace, const MergeOptions& options);

enum class MergeBaseline { kCoarse, kSimilarityIcp, kPointToPlaneIcp };
const char* ToString(MergeBaseline baseline);

// The baselines on the same inputs (the ICP ones load the scans' points).
MergeResult ComputeBaseline(const MergeInputs& inputs, MergeBaseline baseline,
                            const MergeOptions& options);
MergeResult ComputeBaseline(const Workspace& workspace, MergeBaseline baseline,
                            const MergeOptions& options);

// merged/scans.json and merged/report.json as written by the stage.
nlohmann::json MergedScansToJson(const MergeResult& result);
nlohmann::json MergeReportToJson(const MergeResult& result, const MergeOptions& options);

// The stage: ComputeMerge, then merged/ through RunStage (skipped when up to date unless `force`).
StageOutcome RunMergeStage(const Workspace& workspace, const MergeOptions& options, bool force,
                           MergeResult* result = nullptr);

}  // namespace scanmerge::pipeline
