#include "pipeline/completeness.h"

#include <cmath>
#include <limits>
#include <unordered_map>

#include "geom/error.h"
#include "geom/kdtree.h"
#include "render/parallel.h"

namespace scanmerge::pipeline {
namespace {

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

// For each point of `from`, the distance to its nearest point of `to` and that point's index.
void NearestDistances(std::span<const Eigen::Vector3f> from, std::span<const Eigen::Vector3f> to,
                      int threads, std::vector<float>* distances, std::vector<uint32_t>* nearest) {
  distances->assign(from.size(), std::numeric_limits<float>::infinity());
  if (nearest != nullptr) nearest->assign(from.size(), 0);
  if (to.empty() || from.empty()) return;
  const geom::KdTree tree(to);
  // Blocks of points per task keep the hand-out cheap and the result independent of the threads.
  constexpr size_t kBlock = 4096;
  const size_t blocks = (from.size() + kBlock - 1) / kBlock;
  render::ParallelFor(blocks, threads, [&](size_t b) {
    const size_t end = std::min(from.size(), (b + 1) * kBlock);
    for (size_t i = b * kBlock; i < end; ++i) {
      geom::Neighbor n;
      tree.Nearest(from[i], &n);
      (*distances)[i] = std::sqrt(n.distance_squared);
      if (nearest != nullptr) (*nearest)[i] = n.index;
    }
  });
}

}  // namespace

std::vector<Eigen::Vector3f> VoxelDownsample(std::span<const Eigen::Vector3f> points,
                                             double voxel_size) {
  if (!(voxel_size > 0.0) || !std::isfinite(voxel_size)) {
    throw Error("", "voxel_size", "must be finite and > 0");
  }
  std::unordered_map<VoxelKey, size_t, VoxelKeyHash> index;
  index.reserve(points.size());
  std::vector<Eigen::Vector3d> sums;
  std::vector<uint32_t> counts;
  const double inv = 1.0 / voxel_size;
  for (const Eigen::Vector3f& p : points) {
    const Eigen::Vector3d q = p.cast<double>();
    const VoxelKey key{static_cast<int64_t>(std::floor(q.x() * inv)),
                       static_cast<int64_t>(std::floor(q.y() * inv)),
                       static_cast<int64_t>(std::floor(q.z() * inv))};
    auto [it, inserted] = index.emplace(key, sums.size());
    if (inserted) {
      sums.push_back(q);
      counts.push_back(1);
    } else {
      sums[it->second] += q;
      ++counts[it->second];
    }
  }
  std::vector<Eigen::Vector3f> result(sums.size());
  for (size_t i = 0; i < sums.size(); ++i) result[i] = (sums[i] / counts[i]).cast<float>();
  return result;
}

void CloudDistancesOptions::Check() const {
  if (!(voxel_size > 0.0) || !std::isfinite(voxel_size)) {
    throw Error("", "voxel_size", "must be finite and > 0");
  }
  if (threads < 1) throw Error("", "threads", "must be >= 1");
}

CloudDistances ComputeCloudDistances(std::span<const Eigen::Vector3f> reconstruction,
                                     std::span<const Eigen::Vector3f> ground_truth,
                                     const CloudDistancesOptions& options) {
  options.Check();
  CloudDistances d;
  d.voxel_size = options.voxel_size;
  d.reconstruction = VoxelDownsample(reconstruction, options.voxel_size);
  d.ground_truth = VoxelDownsample(ground_truth, options.voxel_size);
  NearestDistances(d.reconstruction, d.ground_truth, options.threads, &d.reconstruction_to_gt,
                   &d.reconstruction_nearest_gt);
  NearestDistances(d.ground_truth, d.reconstruction, options.threads, &d.gt_to_reconstruction,
                   nullptr);
  return d;
}

PrecisionRecall ScoreAt(const CloudDistances& distances, double tau,
                        const std::vector<uint8_t>* gt_in_region) {
  if (!(tau > 0.0) || !std::isfinite(tau)) throw Error("", "tau", "must be finite and > 0");
  if (gt_in_region != nullptr && gt_in_region->size() != distances.ground_truth.size()) {
    throw Error("", "gt_in_region", "must hold one flag per ground-truth point");
  }
  PrecisionRecall score;
  score.tau = tau;
  size_t close_rec = 0;
  for (size_t i = 0; i < distances.reconstruction.size(); ++i) {
    if (gt_in_region != nullptr && !(*gt_in_region)[distances.reconstruction_nearest_gt[i]]) {
      continue;
    }
    ++score.num_reconstruction;
    if (distances.reconstruction_to_gt[i] < tau) ++close_rec;
  }
  size_t close_gt = 0;
  for (size_t i = 0; i < distances.ground_truth.size(); ++i) {
    if (gt_in_region != nullptr && !(*gt_in_region)[i]) continue;
    ++score.num_ground_truth;
    if (distances.gt_to_reconstruction[i] < tau) ++close_gt;
  }
  if (score.num_reconstruction > 0) {
    score.precision = static_cast<double>(close_rec) / score.num_reconstruction;
  }
  if (score.num_ground_truth > 0) {
    score.recall = static_cast<double>(close_gt) / score.num_ground_truth;
  }
  const double sum = score.precision + score.recall;
  if (sum > 0.0) score.fscore = 2.0 * score.precision * score.recall / sum;
  return score;
}

std::vector<PrecisionRecall> ScoreCurve(const CloudDistances& distances,
                                        std::span<const double> taus,
                                        const std::vector<uint8_t>* gt_in_region) {
  std::vector<PrecisionRecall> curve;
  curve.reserve(taus.size());
  for (double tau : taus) curve.push_back(ScoreAt(distances, tau, gt_in_region));
  return curve;
}

std::vector<double> CurveThresholds(double max_tau, int count) {
  if (!(max_tau > 0.0) || !std::isfinite(max_tau)) {
    throw Error("", "max_tau", "must be finite and > 0");
  }
  if (count < 1) throw Error("", "count", "must be >= 1");
  std::vector<double> taus(count);
  for (int i = 0; i < count; ++i) taus[i] = max_tau * (i + 1) / count;
  return taus;
}

}  // namespace scanmerge::pipeline
