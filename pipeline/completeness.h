// Precision, recall and F-score of a reconstruction against a ground-truth cloud, after the Tanks
// and Temples benchmark (Knapitsch et al. 2017), as the paper's Table reconstruction uses them:
// both clouds are resampled on a uniform voxel grid of size τ/2, precision is the share of
// reconstruction points whose nearest ground-truth point is closer than τ, recall the share of
// ground-truth points whose nearest reconstruction point is closer than τ, and
// F = 2 P R / (P + R). The distances are computed once, so a whole curve over τ costs nothing more.
#pragma once

#include <cstdint>
#include <span>
#include <vector>

#include <Eigen/Core>

namespace scanmerge::pipeline {

// One point per occupied voxel of size `voxel_size` (cells floor(x / size)), at the mean of the
// points in it, in the order the voxels were first touched (deterministic). voxel_size > 0.
std::vector<Eigen::Vector3f> VoxelDownsample(std::span<const Eigen::Vector3f> points,
                                             double voxel_size);

struct CloudDistancesOptions {
  double voxel_size = 0.025;  // τ/2 of the reference τ
  int threads = 2;
  void Check() const;
};

// Both clouds downsampled, and each point's distance to the nearest point of the other cloud
// (+inf when the other cloud is empty).
struct CloudDistances {
  double voxel_size = 0.0;
  std::vector<Eigen::Vector3f> reconstruction;
  std::vector<Eigen::Vector3f> ground_truth;
  std::vector<float> reconstruction_to_gt;  // per reconstruction point
  std::vector<float> gt_to_reconstruction;  // per ground-truth point
  // Index into ground_truth of each reconstruction point's nearest ground-truth point (0 when the
  // ground truth is empty), so that a labelling of the ground truth (indoor, outdoor) crops the
  // reconstruction the same way.
  std::vector<uint32_t> reconstruction_nearest_gt;
};

CloudDistances ComputeCloudDistances(std::span<const Eigen::Vector3f> reconstruction,
                                     std::span<const Eigen::Vector3f> ground_truth,
                                     const CloudDistancesOptions& options);

struct PrecisionRecall {
  double tau = 0.0;
  double precision = 0.0;         // in [0, 1]; 0 for an empty reconstruction
  double recall = 0.0;            // in [0, 1]; 0 for an empty ground truth
  double fscore = 0.0;            // 0 when precision + recall is 0
  size_t num_reconstruction = 0;  // points counted (after downsampling and cropping)
  size_t num_ground_truth = 0;
};

// Scores at `tau`. With `gt_in_region` (one flag per ground-truth point), only the ground-truth
// points in the region count, and only the reconstruction points whose nearest ground-truth point
// is in it.
PrecisionRecall ScoreAt(const CloudDistances& distances, double tau,
                        const std::vector<uint8_t>* gt_in_region = nullptr);

// ScoreAt for each τ of `taus`, from the same distances.
std::vector<PrecisionRecall> ScoreCurve(const CloudDistances& distances,
                                        std::span<const double> taus,
                                        const std::vector<uint8_t>* gt_in_region = nullptr);

// `count` thresholds spread evenly over (0, max_tau]: max_tau * (i + 1) / count.
std::vector<double> CurveThresholds(double max_tau, int count);

}  // namespace scanmerge::pipeline
