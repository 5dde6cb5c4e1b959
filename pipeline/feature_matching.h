// Cross-domain matching of Sec. III-B (second half): SIFT on a synthetic view and on a captured
// image, nearest neighbours with Lowe's ratio test and a mutual check, geometric verification by a
// fundamental matrix (MAGSAC), and the filters of the synthetic side: keypoints near Canny edges of
// the synthetic depth map (its depth there is unreliable: the point behind an occluding edge wins
// pixels next to it) and on pixels that hole filling made up are discarded. OpenCV stays in the
// .cpp file: this header names none of its types.
#pragma once

#include <cstdint>
#include <vector>

#include <Eigen/Core>

#include "geom/point_cloud.h"
#include "render/image.h"
#include "render/splat.h"

namespace scanmerge::pipeline {

using SiftDescriptors = Eigen::Matrix<float, Eigen::Dynamic, 128, Eigen::RowMajor>;

// Keypoints in COLMAP's pixel convention (the centre of the top-left pixel is (0.5, 0.5)) and their
// descriptors, row i for keypoint i.
struct FeatureSet {
  std::vector<Eigen::Vector2d> xy;
  SiftDescriptors descriptors;

  size_t size() const { return xy.size(); }
};

struct SiftOptions {
  // Strongest keypoints kept; 0 keeps all.
  int max_features = 4000;
  // OpenCV's defaults (Lowe's paper); the contrast threshold is lower because synthetic views are
  // smoother than photographs.
  int octave_layers = 3;
  double contrast_threshold = 0.02;
  double edge_threshold = 10.0;
  double sigma = 1.6;
  // RootSIFT (L1-normalise, square root): Hellinger distance, better for matching across domains.
  bool root_sift = true;

  // Throws std::invalid_argument for a negative max_features or an out-of-range parameter.
  void Check() const;
};

// SIFT on the grey version of `image` (8-bit: OpenCV's SIFT converts to float itself), resized by
// `scale` in (0, 1] first (area averaging) with the keypoints mapped back to the full image: a
// captured image seen at a longer focal length than the synthetic view it is matched with is
// brought to the view's resolution, so that both show detail at the same scales. Deterministic
// for the same pixels. Throws std::invalid_argument for an empty image or a scale outside (0, 1].
FeatureSet DetectSift(const render::Image<geom::Rgb8>& image, const SiftOptions& options,
                      double scale = 1.0);

struct DepthEdgeOptions {
  // Canny thresholds on the gradient of log depth, in log-depth change per pixel (0.05: a 5 % depth
  // step between neighbours). Pixels without depth count as far beyond the farthest one.
  double canny_low = 0.03;
  double canny_high = 0.08;
  // Keypoints closer than this to an edge (pixels, square neighbourhood) are discarded.
  int dilation_radius = 3;

  void Check() const;
};

// 1 where a synthetic keypoint may stay: a real pixel (mask 1) at least dilation_radius from a
// Canny edge of log depth; else 0. Throws std::invalid_argument for images of different sizes.
render::Image<uint8_t> SyntheticKeypointMask(const render::SplatOutput& view,
                                             const DepthEdgeOptions& options);

// The features whose pixel has allowed(x, y) != 0, in their order.
FeatureSet FilterFeatures(const FeatureSet& features, const render::Image<uint8_t>& allowed);

struct MatchOptions {
  // Lowe's ratio of the nearest to the second-nearest descriptor distance.
  double ratio = 0.8;
  // Keep a match only if it is also the best the other way round.
  bool mutual = true;
  // Fundamental matrix by MAGSAC++: inlier threshold in pixels, confidence, iterations.
  double max_epipolar_error = 2.0;
  double confidence = 0.9999;
  int max_iterations = 10000;
  // Fewer matches than this cannot verify (the 7-point solver needs 7; fewer than this many survive
  // by chance too often).
  int min_matches = 15;

  void Check() const;
};

struct FeatureMatch {
  int index_a = 0;
  int index_b = 0;
};

struct MatchSummary {
  int raw = 0;       // after the ratio test and the mutual check
  int verified = 0;  // inliers of the fundamental matrix
};

// Ratio test (both ways when mutual) by exhaustive L2 search.
std::vector<FeatureMatch> MatchDescriptors(const FeatureSet& a, const FeatureSet& b,
                                           const MatchOptions& options);

// The matches consistent with one fundamental matrix; none when there are fewer than min_matches
// or no model is found.
std::vector<FeatureMatch> VerifyMatches(const FeatureSet& a, const FeatureSet& b,
                                        const std::vector<FeatureMatch>& matches,
                                        const MatchOptions& options);

// MatchDescriptors then VerifyMatches; the summary counts both steps.
std::vector<FeatureMatch> MatchAndVerify(const FeatureSet& a, const FeatureSet& b,
                                         const MatchOptions& options, MatchSummary* summary);

}  // namespace scanmerge::pipeline
