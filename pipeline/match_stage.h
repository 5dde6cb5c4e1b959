// `scanmerge match`: the synthetic views of every scan (synth/<scan>/) matched with the captured
// images and lifted to 3D-3D correspondences between laser points and SfM points (Sec. III-B).
//
// Pairs. A cube face of a scan is matched with every captured image whose SfM centre lies within
// max_distance of the scan's prior origin and whose viewing direction is within max_angle of the
// face's (the face's direction taken into the SfM frame by the prior), leaving out the images the
// scan's aerial views were synthesised for; an aerial view with the image it was synthesised for.
// A scan without a prior gets no ground pairs (a warning says so).
//
// Lifting. A synthetic keypoint names a laser point through the view's index map (it is on a real
// pixel: the mask filter saw to it). A captured keypoint names the SfM track point observed within
// track_radius pixels of it in that image (the nearest), else the point where its pixel's ray first
// hits the SfM mesh (mesh/mesh.ply, when there is one), else nothing and the match is dropped.
//
// Output: matches/<scan>.json (pipeline/correspondences.h) for every scan, and under
// matches/figures/ the synthetic view beside the captured image with the matches drawn, for the
// pairs with the most correspondences (figures_per_scan of them per scan).
#pragma once

#include <span>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <nlohmann/json.hpp>

#include "pipeline/feature_matching.h"
#include "pipeline/stage.h"
#include "pipeline/synth_meta.h"
#include "pipeline/workspace.h"
#include "render/splat.h"

namespace scanmerge::pipeline {

struct MatchStageOptions {
  double max_distance = 5.0;    // m, scan prior origin to image centre (the paper's 5 m)
  double max_angle_deg = 45.0;  // between the face's and the image's viewing directions
  double track_radius = 2.0;    // px, captured keypoint to an observed track point
  bool use_mesh = true;         // fall back to the SfM mesh when no track point is near
  int figures_per_scan = 2;
  // Detect SIFT in a captured image resized to the synthetic view's focal length when that is
  // shorter (cube faces are rendered at fewer pixels per radian than photographs have).
  bool match_resolution = true;
  // Captured images whose SIFT is kept in memory (each is matched with several faces).
  int cache_images = 256;
  SiftOptions sift;
  DepthEdgeOptions depth_edges;
  MatchOptions matching;

  // Throws std::invalid_argument for a value out of range.
  void Check() const;
  // Every option, for the manifest.
  nlohmann::json ToJson() const;
};

struct ScanMatchSummary {
  std::string scan;
  int pairs = 0;
  int raw = 0;
  int verified = 0;
  int ground = 0;  // correspondences from cube faces
  int aerial = 0;
  int track = 0;  // correspondences whose SfM point is a track point
  int mesh = 0;
  double seconds = 0.0;
};

struct MatchStageSummary {
  StageOutcome outcome = StageOutcome::kRan;
  std::vector<ScanMatchSummary> scans;
  // One line per scan.
  std::string Summary() const;
};

// Where the laser surface lies at a synthetic keypoint `xy` (pixels, centre of the top-left pixel
// (0.5, 0.5)) of `view`, in the scan frame: on the plane fitted to the laser points
// (points_in_scan, by the index image) that won the real pixels of the 3 x 3 around xy within 2 %
// of its pixel's depth, when there are five or more and the plane lies within 2 % of that depth;
// else at the depth of xy's pixel on xy's ray. The depth test keeps each pixel's nearest point,
// which on a surface seen at a slant lies at the pixel's near edge, up to half a pixel towards the
// camera (4 cm on an aerial view): so the rendered depth is biased, and so is the image, which
// shows each winner's colour at its pixel's centre, its pattern displaced by the winners' offsets.
// On the plane the point is taken on the ray through xy plus the winners' mean offset from their
// pixels' centres, where the surface the keypoint saw lies; that is half a synthetic pixel, 1.5
// pixels of a ground image matched to a cube face, the same way for a whole scan. xy's pixel must
// hold a laser point (real or filled).
Eigen::Vector3d SurfaceAtFeature(const SynthView& view, const render::SplatOutput& images,
                                 std::span<const Eigen::Vector3f> points_in_scan,
                                 const Eigen::Vector2d& xy);

// Reads scans/, synth/, sparse/, images/ and mesh/ (optional) and writes matches/ through
// RunStage. Throws scanmerge::Error for missing or malformed inputs (a scan without synth output, a
// captured image that is missing or unreadable, an aerial view naming an image the model lacks).
MatchStageSummary RunMatchStage(const Workspace& workspace, const MatchStageOptions& options,
                                bool force);

}  // namespace scanmerge::pipeline
