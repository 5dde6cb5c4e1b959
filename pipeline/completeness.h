// Precision, recall and F-score of reconstructions against the true surface, after the Tanks and
// Temples benchmark (Knapitsch et al. 2017), as the paper's Table reconstruction uses them: the
// ground truth is the surface sampled densely (geom::SurfaceSampler), both clouds are resampled on
// a uniform voxel grid of size τ/2, precision is the share of reconstruction points whose nearest
// ground-truth point is closer than τ, recall the share of ground-truth points whose nearest
// reconstruction point is closer than τ, and F = 2 P R / (P + R).
//
// The dense ground truth (~1e9 samples, ~3e8 voxels on the `small` world) is never held: the
// surface is swept in square columns ("tiles", whole voxels wide, all heights), each tile's samples
// streamed from the sampler and voxelized as they come, scored against every reconstruction, and
// dropped. A tile is voxelized with a margin (the largest threshold) around it, so that distances
// below that threshold are exact, the same as with the whole cloud in memory; larger ones are not
// resolved (+inf) and count as misses at every threshold.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <span>
#include <vector>

#include <Eigen/Core>

#include "geom/surface_sampler.h"
#include "pipeline/surface_visibility.h"

namespace scanmerge::pipeline {

// A voxel's integer cell, and a hash for unordered containers of them.
struct VoxelKey {
  int64_t x, y, z;
  bool operator==(const VoxelKey&) const = default;
};

struct VoxelKeyHash {
  size_t operator()(const VoxelKey& k) const {
    // Large odd multipliers spread neighbouring cells over the buckets.
    return static_cast<size_t>(k.x * 73856093LL ^ k.y * 19349663LL ^ k.z * 83492791LL);
  }
};

// One point per occupied voxel of size `voxel_size` (cells floor(x / size)), at the mean of the
// points in it, in the order the voxels were first touched (deterministic). voxel_size > 0.
std::vector<Eigen::Vector3f> VoxelDownsample(std::span<const Eigen::Vector3f> points,
                                             double voxel_size);

// Two regions a score can be restricted to (indoor and outdoor in eval).
constexpr int kNumRegions = 2;

struct CompletenessOptions {
  double voxel_size = 0.005;  // τ/2 of the reference τ
  // Every τ a score is wanted at, ascending, > 0; the largest is the margin of exact distances.
  std::vector<double> thresholds = {0.01};
  double tile_size = 2.0;  // metres; rounded to whole voxels
  // The ground-truth voxels kept for a picture: the first of each cube of preview_factor^3
  // voxels (1: all of them; 0: none), with their distances to reconstruction `preview_method`.
  int preview_factor = 0;
  int preview_method = 0;
  int threads = 2;
  void Check() const;
};

// What one reconstruction scored against the ground truth.
struct CompletenessDistances {
  std::vector<float> reconstruction_to_gt;  // per point; +inf at or beyond the largest threshold
  // The region of each point's nearest ground-truth voxel; for a point with none within the
  // largest threshold, the region of the nearest patch of the surface.
  std::vector<uint8_t> reconstruction_region;
  // gt_histogram[region][b]: ground-truth voxels whose distance d to the reconstruction has b
  // thresholds <= d (b = thresholds.size(): not closer than any).
  std::array<std::vector<uint64_t>, kNumRegions> gt_histogram;
};

struct Completeness {
  double voxel_size = 0.0;
  std::vector<double> thresholds;
  std::vector<CompletenessDistances> methods;
  std::array<uint64_t, kNumRegions> num_ground_truth = {0, 0};  // voxels per region
  uint64_t num_samples_streamed = 0;  // surface samples drawn (patches on tile borders twice)
  // Ground-truth voxels kept for a picture (CompletenessOptions::preview_factor), and their
  // distances to the preview method's reconstruction (+inf: not within the largest threshold).
  std::vector<Eigen::Vector3f> preview;
  std::vector<float> preview_distance;
};

// Scores every reconstruction against the surface of `sampler`, or the part of it `mask` keeps
// (when given; its pieces cut the sampler's mesh). Each reconstruction is in the
// frame of the sampled mesh and already downsampled: VoxelDownsample(points, voxel_size), so that
// the caller keeps one copy of it and never all the raw clouds at once. `face_region` gives each
// mesh face's region (< kNumRegions), or is empty (all 0); a ground-truth voxel takes the region
// of the face of its first sample. The result does not depend on the threads or the tile size (the
// preview's order does). Throws scanmerge::Error for bad options or a face_region of the wrong
// size.
Completeness ComputeCompleteness(std::span<const std::vector<Eigen::Vector3f>> reconstructions,
                                 const geom::SurfaceSampler& sampler,
                                 std::span<const uint8_t> face_region,
                                 const CompletenessOptions& options,
                                 const SurfaceMask* mask = nullptr);

struct PrecisionRecall {
  double tau = 0.0;
  double precision = 0.0;         // in [0, 1]; 0 for an empty reconstruction
  double recall = 0.0;            // in [0, 1]; 0 for an empty ground truth
  double fscore = 0.0;            // 0 when precision + recall is 0
  size_t num_reconstruction = 0;  // points counted (after downsampling and cropping)
  size_t num_ground_truth = 0;
};

// The scores of `method` at thresholds[threshold]: over every point (region -1), or over the
// ground-truth voxels of `region` and the reconstruction points whose nearest ground-truth voxel is
// in it.
PrecisionRecall ScoreAt(const Completeness& completeness, size_t method, size_t threshold,
                        int region = -1);

// `count` thresholds spread evenly over (0, max_tau]: max_tau * (i + 1) / count.
std::vector<double> CurveThresholds(double max_tau, int count);

}  // namespace scanmerge::pipeline
