// A structure-from-motion simulator that does the feature work for real and gets the geometry wrong
// the way SfM does. Each rendered image gives OpenCV SIFT keypoints whose true surface points come
// from the rendered depth; overlapping image pairs are matched (ratio test, mutual check) and
// "geometrically verified" against the true epipolar geometry, which keeps the wrong matches that
// real RANSAC keeps too (those near the epipolar line, as on repeated bricks). Tracks are chained
// and triangulated from the drifted SfM poses (sim/sfm_error.h) with pixel noise. Low-texture
// surfaces give few keypoints, so they end up with few, noisy points by themselves.
#pragma once

#include <cstdint>
#include <memory>
#include <vector>

#include <Eigen/Core>

#include "geom/reconstruction.h"
#include "sim/rigs.h"
#include "sim/sfm_error.h"
#include "sim/view_renderer.h"

namespace scanmerge::sim {

struct SfmSimulatorOptions {
  int max_features = 2000;  // SIFT keypoints per image, strongest first
  double contrast_threshold =
      0.02;                         // SIFT's (OpenCV default 0.04): renders are cleaner than photos
  double ratio = 0.8;               // Lowe's ratio test
  int min_pair_inliers = 15;        // verified matches a pair needs to count (COLMAP's default)
  double epipolar_threshold = 4.0;  // px: matches farther from the true epipolar line are rejected
  double correct_tolerance =
      3.0;                       // px: a match is right when it lands this close to the true point
  double min_overlap = 0.2;      // share of A's features visible in B for the pair to be matched
  int max_pairs_per_image = 12;  // the most-overlapping partners of each image
  double pixel_noise = 0.5;      // px, sigma of the noise on each observation
  bool noise_scales_with_feature_size =
      true;  // sigma * (keypoint size / 4 px): blobs localize worse
  bool keep_wrong_matches =
      true;  // false: verified with the true point instead of the epipolar line
  double max_reprojection_error = 4.0;  // px: observations beyond are dropped, as COLMAP filters
  double min_triangulation_angle_deg = 1.5;
  // A global bundle adjustment of the triangulated model, as every SfM ends with one: the poses
  // move off the drifted ones to fit the noisy and wrong observations, so that a later merge
  // starts from a reprojection optimum, as it would from COLMAP (optimize/generalized_ba.h, with
  // its camera priors and stations).
  bool bundle_adjust = true;
  int threads = 0;  // 0: all hardware threads
  void Check() const;
};

// What a simulated SfM point really is.
struct SfmPointTruth {
  uint64_t point3D_id = 0;
  Eigen::Vector3d world = Eigen::Vector3d::Zero();  // the surface point its first observation saw
  int32_t face = -1;                                // the scene face there
  bool consistent = true;  // every observation sees that same point (no wrong match in the track)
};

struct SfmSummary {
  int num_images = 0;
  size_t num_features = 0;
  size_t num_pairs = 0;
  size_t num_matches = 0;         // after ratio test and mutual check
  size_t num_verified = 0;        // after the epipolar check
  size_t num_wrong_verified = 0;  // verified but not the same surface point
  size_t num_points = 0;
  size_t num_observations = 0;
  double mean_track_length = 0.0;
  // sqrt(sum r^2 / sum (2 n_obs - 3)): the pixel noise the residuals imply after triangulation.
  double noise_estimate = 0.0;
};

struct SfmResult {
  geom::Reconstruction model;        // in the SfM frame, COLMAP conventions
  std::vector<SfmPointTruth> truth;  // one per point, in model.points3D order
  SfmSummary summary;
};

class SfmSimulator {
 public:
  explicit SfmSimulator(const SfmSimulatorOptions& options);
  ~SfmSimulator();

  // Extracts the features of one image and appends it; the image itself can be dropped
  // afterwards. Views must share a camera object per rig: images with equal intrinsics get one
  // COLMAP camera.
  void AddImage(const CapturedView& view, const RenderedView& rendered);
  // For extraction in parallel: ResizeImages(n) makes n empty image slots, SetImage(i, ...) fills
  // slot i as AddImage would; SetImage may run concurrently for distinct slots. Throws
  // std::out_of_range for a slot past the end.
  void ResizeImages(size_t num_images);
  void SetImage(size_t index, const CapturedView& view, const RenderedView& rendered);
  size_t NumImages() const;

  // Pairs, matches, tracks and triangulation; `error` maps the true poses to SfM poses. Throws
  // std::logic_error when a slot of ResizeImages was never filled.
  SfmResult Reconstruct(const SfmError& error) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace scanmerge::sim
