#include "optimize/umeyama.h"

#include <cmath>
#include <stdexcept>

#include <Eigen/SVD>

namespace scanmerge::optimize {
namespace {

// The second singular value of the cross-covariance relative to the first below which the points
// are taken as collinear: the rotation about their line would then be fixed by rounding errors
// alone.
constexpr double kRankTolerance = 1e-10;

// `weights` is empty for unit weights.
std::optional<geom::Sim3> Solve(std::span<const Eigen::Vector3d> source,
                                std::span<const Eigen::Vector3d> target,
                                std::span<const double> weights, bool with_scale) {
  if (source.size() != target.size()) {
    throw std::invalid_argument("EstimateSim3: source and target differ in length");
  }
  const auto weight = [&](size_t i) { return weights.empty() ? 1.0 : weights[i]; };

  size_t count = 0;
  double weight_sum = 0.0;
  Eigen::Vector3d source_mean = Eigen::Vector3d::Zero();
  Eigen::Vector3d target_mean = Eigen::Vector3d::Zero();
  for (size_t i = 0; i < source.size(); ++i) {
    const double w = weight(i);
    if (w == 0.0) continue;
    if (!source[i].allFinite() || !target[i].allFinite()) return std::nullopt;
    ++count;
    weight_sum += w;
    source_mean += w * source[i];
    target_mean += w * target[i];
  }
  if (count < 3 || !(weight_sum > 0.0)) return std::nullopt;
  source_mean /= weight_sum;
  target_mean /= weight_sum;

  // Variance of the source and the target-by-source cross-covariance, both about the means (a
  // second pass, which keeps far-off coordinates from cancelling).
  double source_variance = 0.0;
  Eigen::Matrix3d covariance = Eigen::Matrix3d::Zero();
  for (size_t i = 0; i < source.size(); ++i) {
    const double w = weight(i);
    if (w == 0.0) continue;
    const Eigen::Vector3d xs = source[i] - source_mean;
    source_variance += w * xs.squaredNorm();
    covariance += w * (target[i] - target_mean) * xs.transpose();
  }
  source_variance /= weight_sum;
  covariance /= weight_sum;

  const Eigen::JacobiSVD<Eigen::Matrix3d> svd(covariance,
                                              Eigen::ComputeFullU | Eigen::ComputeFullV);
  const Eigen::Vector3d& d = svd.singularValues();
  if (!(d(0) > 0.0) || !(d(1) > kRankTolerance * d(0))) return std::nullopt;

  // Flip the weakest axis where U V^T would be a reflection. With rank 2 the sign of
  // det(U) det(V) is the one Umeyama's rank-deficient case asks for, so one rule serves both.
  Eigen::Vector3d signs = Eigen::Vector3d::Ones();
  if (svd.matrixU().determinant() * svd.matrixV().determinant() < 0.0) signs(2) = -1.0;
  const Eigen::Matrix3d rotation = svd.matrixU() * signs.asDiagonal() * svd.matrixV().transpose();
  const double scale = with_scale ? d.dot(signs) / source_variance : 1.0;
  if (!std::isfinite(scale) || !(scale > 0.0)) return std::nullopt;
  const Eigen::Vector3d translation = target_mean - scale * rotation * source_mean;
  if (!translation.allFinite()) return std::nullopt;
  return geom::Sim3(scale, Eigen::Quaterniond(rotation), translation);
}

}  // namespace

std::optional<geom::Sim3> EstimateSim3(std::span<const Eigen::Vector3d> source,
                                       std::span<const Eigen::Vector3d> target, bool with_scale) {
  return Solve(source, target, {}, with_scale);
}

std::optional<geom::Sim3> EstimateSim3Weighted(std::span<const Eigen::Vector3d> source,
                                               std::span<const Eigen::Vector3d> target,
                                               std::span<const double> weights, bool with_scale) {
  if (weights.size() != source.size()) {
    throw std::invalid_argument("EstimateSim3Weighted: one weight per pair expected");
  }
  for (double w : weights) {
    if (!std::isfinite(w) || w < 0.0) {
      throw std::invalid_argument("EstimateSim3Weighted: weights must be finite and >= 0");
    }
  }
  return Solve(source, target, weights, with_scale);
}

}  // namespace scanmerge::optimize
