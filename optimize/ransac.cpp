#include "optimize/ransac.h"

#include <algorithm>
#include <array>
#include <climits>
#include <cmath>
#include <limits>
#include <optional>
#include <random>
#include <sstream>
#include <stdexcept>

#include "optimize/umeyama.h"

namespace scanmerge::optimize {
namespace {

// An unbiased index in [0, n). std::mt19937_64 is specified bit for bit by the standard, but
// std::uniform_int_distribution is not, so the reduction to [0, n) is ours (rejection of the top
// partial block).
uint64_t UniformIndex(std::mt19937_64& rng, uint64_t n) {
  constexpr uint64_t kMax = std::numeric_limits<uint64_t>::max();
  const uint64_t limit = kMax - kMax % n;
  uint64_t x = rng();
  while (x >= limit) x = rng();
  return x % n;
}

// Twice the area over the longest side: the triangle's smallest altitude, 0 when points coincide.
double SmallestAltitude(const Eigen::Vector3d& a, const Eigen::Vector3d& b,
                        const Eigen::Vector3d& c) {
  const double longest = std::max({(b - a).norm(), (c - b).norm(), (a - c).norm()});
  if (!(longest > 0.0)) return 0.0;
  return (b - a).cross(c - a).norm() / longest;
}

// MSAC: the squared residual truncated at the threshold, summed (see ransac.h).
struct Score {
  int num_inliers = 0;
  double loss = 0.0;

  bool BetterThan(const Score& other) const {
    if (loss != other.loss) return loss < other.loss;
    return num_inliers > other.num_inliers;
  }
};

class Scorer {
 public:
  Scorer(std::span<const Eigen::Vector3d> source, std::span<const Eigen::Vector3d> target,
         double threshold)
      : source_(source), target_(target), threshold_squared_(threshold * threshold) {}

  // With `inliers` non-null, also lists them in ascending order.
  Score Evaluate(const geom::Sim3& model, std::vector<int>* inliers = nullptr) const {
    const Eigen::Matrix3d sr = model.scale * model.rotation.toRotationMatrix();
    Score score;
    if (inliers != nullptr) inliers->clear();
    for (size_t i = 0; i < source_.size(); ++i) {
      const double r2 = (target_[i] - (sr * source_[i] + model.translation)).squaredNorm();
      // NaN compares false, so a non-finite pair is never an inlier.
      if (r2 <= threshold_squared_) {
        ++score.num_inliers;
        score.loss += r2;
        if (inliers != nullptr) inliers->push_back(static_cast<int>(i));
      } else {
        score.loss += threshold_squared_;
      }
    }
    return score;
  }

 private:
  std::span<const Eigen::Vector3d> source_;
  std::span<const Eigen::Vector3d> target_;
  double threshold_squared_;
};

void FillResidualStatistics(std::span<const Eigen::Vector3d> source,
                            std::span<const Eigen::Vector3d> target, Sim3RansacResult* result) {
  std::vector<double> residuals;
  residuals.reserve(result->inliers.size());
  double squared_sum = 0.0;
  for (int i : result->inliers) {
    const double r = (target[i] - result->sim3 * source[i]).norm();
    residuals.push_back(r);
    squared_sum += r * r;
  }
  result->num_inliers = static_cast<int>(residuals.size());
  if (residuals.empty()) return;
  const size_t n = residuals.size();
  result->residual_rms = std::sqrt(squared_sum / static_cast<double>(n));
  std::sort(residuals.begin(), residuals.end());
  result->residual_median =
      n % 2 == 1 ? residuals[n / 2] : 0.5 * (residuals[n / 2 - 1] + residuals[n / 2]);
  result->residual_max = residuals.back();
}

}  // namespace

void Sim3RansacOptions::Check() const {
  if (num_samples < 1) throw std::invalid_argument("Sim3RansacOptions: num_samples must be >= 1");
  if (!std::isfinite(inlier_threshold) || !(inlier_threshold > 0.0)) {
    throw std::invalid_argument("Sim3RansacOptions: inlier_threshold must be finite and > 0");
  }
  if (min_inliers < 3) throw std::invalid_argument("Sim3RansacOptions: min_inliers must be >= 3");
  if (!std::isfinite(min_sample_spread) || min_sample_spread < 0.0) {
    throw std::invalid_argument("Sim3RansacOptions: min_sample_spread must be finite and >= 0");
  }
  if (max_refit_iterations < 0) {
    throw std::invalid_argument("Sim3RansacOptions: max_refit_iterations must be >= 0");
  }
  if (!(confidence > 0.0 && confidence < 1.0)) {
    throw std::invalid_argument("Sim3RansacOptions: confidence must be in (0, 1)");
  }
}

const char* ToString(Sim3RansacStatus status) {
  switch (status) {
    case Sim3RansacStatus::kSuccess:
      return "success";
    case Sim3RansacStatus::kTooFewCorrespondences:
      return "too few correspondences";
    case Sim3RansacStatus::kDegenerateSamples:
      return "every sample was degenerate";
    case Sim3RansacStatus::kTooFewInliers:
      return "too few inliers";
  }
  return "unknown";
}

std::string Sim3RansacResult::Summary() const {
  std::ostringstream out;
  out << ToString(status) << ": " << num_inliers << " inliers, residual rms " << residual_rms
      << " median " << residual_median << " max " << residual_max << ", scale " << sim3.scale
      << ", " << num_samples_tried << " samples (" << num_degenerate_samples << " degenerate), "
      << num_refits << " refits";
  return out.str();
}

int RequiredRansacSamples(double inlier_ratio, double confidence, int sample_size) {
  if (!(inlier_ratio >= 0.0 && inlier_ratio <= 1.0)) {
    throw std::invalid_argument("RequiredRansacSamples: inlier_ratio must be in [0, 1]");
  }
  if (!(confidence > 0.0 && confidence < 1.0)) {
    throw std::invalid_argument("RequiredRansacSamples: confidence must be in (0, 1)");
  }
  if (sample_size < 1)
    throw std::invalid_argument("RequiredRansacSamples: sample_size must be >= 1");
  const double all_inliers = std::pow(inlier_ratio, sample_size);
  if (all_inliers >= 1.0) return 1;
  const double log_miss = std::log1p(-all_inliers);  // < 0, or 0 when all_inliers underflows
  if (log_miss == 0.0) return INT_MAX;
  const double n = std::ceil(std::log1p(-confidence) / log_miss);
  if (!(n < static_cast<double>(INT_MAX))) return INT_MAX;
  return std::max(1, static_cast<int>(n));
}

Sim3RansacResult EstimateSim3Ransac(std::span<const Eigen::Vector3d> source,
                                    std::span<const Eigen::Vector3d> target,
                                    const Sim3RansacOptions& options) {
  options.Check();
  if (source.size() != target.size()) {
    throw std::invalid_argument("EstimateSim3Ransac: source and target differ in length");
  }
  Sim3RansacResult result;
  const size_t n = source.size();
  if (n < 3 || n < static_cast<size_t>(options.min_inliers)) {
    result.status = Sim3RansacStatus::kTooFewCorrespondences;
    return result;
  }

  const Scorer scorer(source, target, options.inlier_threshold);
  std::mt19937_64 rng(options.seed);
  std::optional<geom::Sim3> best_model;
  Score best_score;
  int sample_budget = options.num_samples;
  std::array<Eigen::Vector3d, 3> sample_source;
  std::array<Eigen::Vector3d, 3> sample_target;
  while (result.num_samples_tried < sample_budget) {
    ++result.num_samples_tried;
    // Three distinct indices, uniformly.
    std::array<size_t, 3> index;
    index[0] = UniformIndex(rng, n);
    do index[1] = UniformIndex(rng, n);
    while (index[1] == index[0]);
    do index[2] = UniformIndex(rng, n);
    while (index[2] == index[0] || index[2] == index[1]);
    for (int k = 0; k < 3; ++k) {
      sample_source[k] = source[index[k]];
      sample_target[k] = target[index[k]];
    }
    // Written as !(a >= b) so that a NaN altitude (non-finite points) is degenerate too.
    if (!(SmallestAltitude(sample_source[0], sample_source[1], sample_source[2]) >=
          options.min_sample_spread) ||
        !(SmallestAltitude(sample_target[0], sample_target[1], sample_target[2]) >=
          options.min_sample_spread)) {
      ++result.num_degenerate_samples;
      continue;
    }
    const std::optional<geom::Sim3> model =
        EstimateSim3(sample_source, sample_target, options.with_scale);
    if (!model) {
      ++result.num_degenerate_samples;
      continue;
    }
    const Score score = scorer.Evaluate(*model);
    if (!best_model || score.BetterThan(best_score)) {
      best_model = model;
      best_score = score;
      if (options.adaptive_stopping) {
        const int required = RequiredRansacSamples(
            static_cast<double>(score.num_inliers) / static_cast<double>(n), options.confidence);
        sample_budget = std::min(options.num_samples, required);
      }
    }
  }
  if (!best_model) {
    result.status = Sim3RansacStatus::kDegenerateSamples;
    return result;
  }

  // Least squares on the inliers, adopted when it lowers the loss (it cannot raise it: it is the
  // optimum of the inliers' untruncated part), repeated while the inlier set changes, since on an
  // unchanged set the next refit would give the same model.
  std::vector<int> inliers;
  scorer.Evaluate(*best_model, &inliers);
  std::vector<Eigen::Vector3d> inlier_source;
  std::vector<Eigen::Vector3d> inlier_target;
  for (int iteration = 0; iteration < options.max_refit_iterations; ++iteration) {
    inlier_source.clear();
    inlier_target.clear();
    for (int i : inliers) {
      inlier_source.push_back(source[i]);
      inlier_target.push_back(target[i]);
    }
    const std::optional<geom::Sim3> refit =
        EstimateSim3(inlier_source, inlier_target, options.with_scale);
    if (!refit) break;
    std::vector<int> refit_inliers;
    const Score refit_score = scorer.Evaluate(*refit, &refit_inliers);
    if (!refit_score.BetterThan(best_score)) break;
    const bool changed = refit_inliers != inliers;
    best_model = refit;
    best_score = refit_score;
    inliers = std::move(refit_inliers);
    ++result.num_refits;
    if (!changed) break;
  }

  result.sim3 = *best_model;
  result.inliers = std::move(inliers);
  FillResidualStatistics(source, target, &result);
  result.status = result.num_inliers >= options.min_inliers ? Sim3RansacStatus::kSuccess
                                                            : Sim3RansacStatus::kTooFewInliers;
  return result;
}

}  // namespace scanmerge::optimize
