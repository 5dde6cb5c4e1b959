// RANSAC for a similarity between 3D-3D correspondences (the paper's coarse registration, Sec.
// III-C): minimal samples of 3 pairs, Umeyama's solver inside, then least-squares refits on the
// inliers.
//
// Scoring: MSAC's truncated loss, sum_i min(r_i^2, tau^2) with tau = inlier_threshold, lower is
// better (equal losses go to more inliers). It is the paper's inlier count with each inlier's
// squared residual as a tie-break folded in: (outliers) tau^2 + sum over inliers r^2. We do not
// score by the count alone because the count prefers a sample model bent to catch one more
// borderline outlier over the accurate one, and then rejects the least-squares refit that drops
// that outlier again; under the truncated loss a refit on the inliers lowers their part of the loss
// by construction. An inlier is still r <= tau, as the paper defines it, and the count is what
// min_inliers checks.
//
// How many samples: with an inlier ratio w, a sample of 3 is all inliers with probability about
// w^3, so N samples find one with probability 1 - (1 - w^3)^N. The paper's 100 samples give 93 % at
// w = 0.3 (70 % outliers); RequiredRansacSamples gives the N for a wanted confidence p,
// ceil(log(1 - p) / log(1 - w^3)): 169 for w = 0.3 and p = 0.99, 337 for p = 0.9999, 19 for w = 0.6
// and p = 0.99.
#pragma once

#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "geom/rigid3.h"

namespace scanmerge::optimize {

struct Sim3RansacOptions {
  // Minimal samples drawn (the paper: 100). Degenerate samples (see min_sample_spread) count too,
  // so the work is bounded whatever the data.
  int num_samples = 100;
  // A pair is an inlier when ||x_target - T x_source|| <= inlier_threshold, in target units (the
  // paper: 0.1 m in the GPS-scaled SfM frame).
  double inlier_threshold = 0.1;
  // Fewest inliers of an accepted model. Any 3 pairs that agree with each other (they fix the 7
  // parameters with only 2 equations to spare) support their own model, so support must go well
  // beyond 3 to mean anything.
  int min_inliers = 10;
  // A sample is skipped when its triangle's smallest altitude is below this, in the source frame or
  // in the target frame: a thin triangle fixes the rotation about its long side no better than
  // noise / altitude.
  double min_sample_spread = 0.1;
  // Estimate the scale (the paper's s_i); false fixes it at 1 (rigid).
  bool with_scale = true;
  // Least-squares refits on all inliers, repeated while they lower the loss and change (mostly:
  // grow) the inlier set, at most this many times.
  int max_refit_iterations = 10;
  // Stop early once the number of samples drawn reaches RequiredRansacSamples(best inlier ratio,
  // confidence); never more than num_samples in any case.
  bool adaptive_stopping = false;
  double confidence = 0.99;
  // The same seed and input give the same result on every platform: std::mt19937_64 is specified
  // bit for bit, and the reduction to indices is ours rather than a <random> distribution's.
  uint64_t seed = 0;

  // Throws std::invalid_argument unless num_samples >= 1, inlier_threshold > 0, min_inliers >= 3,
  // min_sample_spread >= 0, max_refit_iterations >= 0 and confidence in (0, 1), all finite.
  void Check() const;
};

enum class Sim3RansacStatus {
  kSuccess,
  kTooFewCorrespondences,  // fewer pairs than 3 or than min_inliers
  kDegenerateSamples,      // every sample drawn was degenerate (collinear or coincident points)
  kTooFewInliers,          // the best model has fewer than min_inliers inliers
};

const char* ToString(Sim3RansacStatus status);

struct Sim3RansacResult {
  Sim3RansacStatus status = Sim3RansacStatus::kTooFewCorrespondences;
  // target_from_source. Identity unless a model was found; on kTooFewInliers it is the best model
  // found, with its inliers below, for the caller's report.
  geom::Sim3 sim3;
  std::vector<int> inliers;  // indices into the correspondences, ascending
  int num_inliers = 0;
  // Residuals ||x_target - T x_source|| of the inliers, in target units; 0 without inliers.
  double residual_rms = 0.0;
  double residual_median = 0.0;
  double residual_max = 0.0;
  int num_samples_tried = 0;       // samples drawn, degenerate ones included
  int num_degenerate_samples = 0;  // of those, skipped by the spread check or the solver
  int num_refits = 0;              // refits on the inliers that were kept

  bool success() const { return status == Sim3RansacStatus::kSuccess; }
  // One line: status, inliers of total, residual statistics, samples.
  std::string Summary() const;
};

// The similarity x_target ~ s R x_source + t from pairs (source[i], target[i]). Throws
// std::invalid_argument when the spans differ in length or the options fail Check(); a non-finite
// point is never an inlier.
Sim3RansacResult EstimateSim3Ransac(std::span<const Eigen::Vector3d> source,
                                    std::span<const Eigen::Vector3d> target,
                                    const Sim3RansacOptions& options = {});

// Samples of `sample_size` needed to draw at least one all-inlier sample with probability
// `confidence`, at inlier ratio `inlier_ratio`: ceil(log(1 - p) / log(1 - w^k)), 1 for w = 1, and
// INT_MAX where it would overflow or w = 0. Throws std::invalid_argument unless w in [0, 1],
// p in (0, 1) and sample_size >= 1.
int RequiredRansacSamples(double inlier_ratio, double confidence, int sample_size = 3);

}  // namespace scanmerge::optimize
