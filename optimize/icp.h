// The two ICP baselines of the paper's comparison (Table comparison):
// - SimilarityIcp, after Knapitsch et al. (Tanks and Temples), who register the image-based points
//   to the laser points by ICP extended to a similarity (Lin et al.): nearest neighbours in a k-d
//   tree, pairs beyond a distance gate dropped, the worst pairs trimmed (Chetverikov's trimmed
//   ICP), then Umeyama's least-squares similarity, repeated.
// - PointToPlaneIcp, after Schöps et al. (ETH3D), who align the laser scans by point-to-plane ICP
//   (Chen and Medioni): the same pairing, then the rigid motion minimising the distances to the
//   target's tangent planes, linearised (small-angle) and solved as 6 x 6 normal equations. The
//   initial scale is kept: Chen and Medioni's alignment is rigid.
// Both move the source onto the target and return target_from_source. AlignScansToEachOther runs
// the second between laser scans, as Schöps et al. use it.
#pragma once

#include <span>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "geom/kdtree.h"
#include "geom/rigid3.h"

namespace scanmerge::optimize {

struct IcpOptions {
  int max_iterations = 50;
  // Pairs farther apart than this (target units, after the current transform) are dropped.
  double max_distance = 0.25;
  // Of the pairs within the gate, the closest fraction is kept (1: all).
  double trim_fraction = 0.9;
  // Converged when an iteration moves no source point by more than this (target units).
  double min_motion = 1e-5;
  // Fewest pairs an update needs; with fewer the ICP stops where it is.
  int min_pairs = 10;
  // Throws std::invalid_argument unless max_iterations >= 0, max_distance > 0, trim_fraction in
  // (0, 1], min_motion >= 0 and min_pairs >= 3, all finite.
  void Check() const;
};

struct IcpSummary {
  int iterations = 0;
  int num_pairs = 0;         // pairs used by the last update
  double initial_rms = 0.0;  // of the kept pairs (point-to-point or point-to-plane distance)
  double final_rms = 0.0;
  bool converged = false;
  std::string BriefReport() const;
};

// Similarity target_from_source from `initial`. `target_tree` indexes `target`.
geom::Sim3 SimilarityIcp(std::span<const Eigen::Vector3d> source,
                         std::span<const Eigen::Vector3f> target, const geom::KdTree& target_tree,
                         const geom::Sim3& initial, const IcpOptions& options,
                         IcpSummary* summary = nullptr);

// Unit normals of `points` from the principal axes of each point's k nearest neighbours (the
// tree indexes `points`); zero where the neighbourhood is degenerate (fewer than 3 or collinear).
std::vector<Eigen::Vector3f> EstimateNormals(std::span<const Eigen::Vector3f> points,
                                             const geom::KdTree& tree, int k = 12);

// Point-to-plane ICP: target_from_source = (rigid update) * initial, the scale of `initial` kept.
// Pairs whose target point has a zero normal are skipped.
geom::Sim3 PointToPlaneIcp(std::span<const Eigen::Vector3d> source,
                           std::span<const Eigen::Vector3f> target,
                           std::span<const Eigen::Vector3f> target_normals,
                           const geom::KdTree& target_tree, const geom::Sim3& initial,
                           const IcpOptions& options, IcpSummary* summary = nullptr);

// Laser scans aligned to one another by point-to-plane ICP, as Schöps et al. align theirs before
// the images: in `rounds` passes, each scan in turn moved rigidly onto the union of the others at
// their current poses, expressed in its own frame (so the options' distances are its units).
// points[i] are scan i's points in its frame (downsampled by the caller) and normals[i] their unit
// normals (EstimateNormals); at most max_source_points of them, evenly strided, are its ICP
// source. world_from_scan[i] is its starting pose; scales are kept. A scan that meets fewer than
// options.min_pairs of the others' points stays where it is (scans that barely overlap are the
// weakness the paper names). Throws std::invalid_argument for lists of different lengths, a
// normal list that does not match its points, rounds < 0 or max_source_points < 1.
std::vector<geom::Sim3> AlignScansToEachOther(std::span<const std::vector<Eigen::Vector3f>> points,
                                              std::span<const std::vector<Eigen::Vector3f>> normals,
                                              std::vector<geom::Sim3> world_from_scan, int rounds,
                                              int max_source_points, const IcpOptions& options);

}  // namespace scanmerge::optimize
