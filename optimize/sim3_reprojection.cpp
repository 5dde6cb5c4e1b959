#include "optimize/sim3_reprojection.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <optional>
#include <stdexcept>

#include <ceres/ceres.h>
#include <ceres/rotation.h>
#include <fmt/format.h>
#include <Eigen/Eigenvalues>
#include <Eigen/Geometry>

namespace scanmerge::optimize {
namespace {

// The 7 parameters of a refit, as increments on the current estimate {s0, R0, t0}:
// angle-axis w, translation t and log-scale l, so that sfm_from_scan x = s0 e^l exp(w) R0 x + t.
// Working about the current estimate keeps the angle-axis small (no wrap) and makes the Jacobian's
// rotation columns radians, which the covariance wants.
constexpr int kNumParams = 7;

class ReprojectionResidual {
 public:
  ReprojectionResidual(const Sim3Observation& observation, const Eigen::Vector3d& rotated,
                       double scale0)
      : model_(observation.camera->model),
        cam_rotation_(observation.cam_from_sfm.rotation.toRotationMatrix()),
        cam_translation_(observation.cam_from_sfm.translation),
        rotated_(rotated),
        scale0_(scale0),
        xy_(observation.xy) {
    std::copy(observation.camera->params.begin(), observation.camera->params.end(),
              params_.begin());
  }

  template <typename T>
  bool operator()(const T* p, T* residual) const {
    const T point[3] = {T(rotated_.x()), T(rotated_.y()), T(rotated_.z())};
    T turned[3];
    ceres::AngleAxisRotatePoint(p, point, turned);
    const T scale = T(scale0_) * exp(p[6]);
    Eigen::Matrix<T, 3, 1> x_sfm;
    for (int i = 0; i < 3; ++i) x_sfm[i] = scale * turned[i] + p[3 + i];
    const Eigen::Matrix<T, 3, 1> x_cam =
        cam_rotation_.cast<T>() * x_sfm + cam_translation_.cast<T>();
    if (!(x_cam.z() > T(0))) return false;
    std::array<T, geom::kMaxCameraParams> params;
    for (int i = 0; i < geom::kMaxCameraParams; ++i) params[i] = T(params_[i]);
    T px = T(0), py = T(0);
    geom::ImgFromCam(model_, params.data(), x_cam.x(), x_cam.y(), x_cam.z(), &px, &py);
    residual[0] = px - T(xy_.x());
    residual[1] = py - T(xy_.y());
    return true;
  }

 private:
  geom::CameraModel model_;
  std::array<double, geom::kMaxCameraParams> params_{};
  Eigen::Matrix3d cam_rotation_;
  Eigen::Vector3d cam_translation_;
  Eigen::Vector3d rotated_;  // R0 x
  double scale0_;
  Eigen::Vector2d xy_;
};

// log(s0 e^l / prior) / sigma.
class ScalePriorResidual {
 public:
  ScalePriorResidual(double log_scale0_over_prior, double sigma)
      : offset_(log_scale0_over_prior), inv_sigma_(1.0 / sigma) {}
  template <typename T>
  bool operator()(const T* p, T* residual) const {
    residual[0] = (p[6] + T(offset_)) * T(inv_sigma_);
    return true;
  }

 private:
  double offset_;
  double inv_sigma_;
};

// Pixel residual of an observation under `sfm_from_scan`; +inf behind the camera.
double ResidualPx(const Sim3Observation& o, const geom::Sim3& sfm_from_scan) {
  const Eigen::Vector3d x_cam = o.cam_from_sfm * (sfm_from_scan * o.point_in_scan);
  if (!(x_cam.z() > 0.0)) return std::numeric_limits<double>::infinity();
  return (o.camera->ImgFromCam(x_cam) - o.xy).norm();
}

std::vector<int> Select(const std::vector<Sim3Observation>& observations,
                        const geom::Sim3& sfm_from_scan, double threshold) {
  std::vector<int> inliers;
  for (size_t i = 0; i < observations.size(); ++i) {
    if (ResidualPx(observations[i], sfm_from_scan) <= threshold) {
      inliers.push_back(static_cast<int>(i));
    }
  }
  return inliers;
}

geom::Sim3 Apply(const geom::Sim3& current, const std::array<double, kNumParams>& p) {
  Eigen::Vector3d w(p[0], p[1], p[2]);
  const double angle = w.norm();
  const Eigen::Quaterniond turn = angle > 0.0
                                      ? Eigen::Quaterniond(Eigen::AngleAxisd(angle, w / angle))
                                      : Eigen::Quaterniond::Identity();
  geom::Sim3 next;
  next.scale = current.scale * std::exp(p[6]);
  next.rotation = (turn * current.rotation).normalized();
  next.translation = Eigen::Vector3d(p[3], p[4], p[5]);
  return next;
}

// The problem of one refit about `current` on the given inliers; `p` holds the increments.
struct RefitProblem {
  RefitProblem(const std::vector<Sim3Observation>& observations, const std::vector<int>& inliers,
               const geom::Sim3& current, const Sim3ReprojectionOptions& options) {
    p = {0, 0, 0, current.translation.x(), current.translation.y(), current.translation.z(), 0};
    for (int i : inliers) {
      const Sim3Observation& o = observations[static_cast<size_t>(i)];
      auto* cost = new ceres::AutoDiffCostFunction<ReprojectionResidual, 2, kNumParams>(
          new ReprojectionResidual(o, current.rotation * o.point_in_scan, current.scale));
      pixel_blocks.push_back(
          problem.AddResidualBlock(cost, new ceres::HuberLoss(options.huber_px), p.data()));
    }
    if (options.scale_prior_sigma > 0.0) {
      problem.AddResidualBlock(
          new ceres::AutoDiffCostFunction<ScalePriorResidual, 1, kNumParams>(new ScalePriorResidual(
              std::log(current.scale / options.scale_prior), options.scale_prior_sigma)),
          nullptr, p.data());
    } else {
      problem.SetManifold(p.data(), new ceres::SubsetManifold(kNumParams, {6}));
    }
  }

  std::array<double, kNumParams> p;
  ceres::Problem problem;
  std::vector<ceres::ResidualBlockId> pixel_blocks;
};

// One Ceres solve on the given inliers from `current`; nullopt when Ceres found no usable solution.
std::optional<geom::Sim3> Refine(const std::vector<Sim3Observation>& observations,
                                 const std::vector<int>& inliers, const geom::Sim3& current,
                                 const Sim3ReprojectionOptions& options) {
  RefitProblem refit(observations, inliers, current, options);
  ceres::Solver::Options solver;
  solver.linear_solver_type = ceres::DENSE_QR;
  solver.max_num_iterations = options.max_num_iterations;
  solver.num_threads = 1;
  solver.logging_type = ceres::SILENT;
  ceres::Solver::Summary summary;
  ceres::Solve(solver, &refit.problem, &summary);
  if (!summary.IsSolutionUsable()) return std::nullopt;
  return Apply(current, refit.p);
}

struct Linearization {
  Eigen::Matrix<double, kNumParams, kNumParams> information_px;  // J^T J of the pixel residuals
  double sum_squared_px = 0.0;
};

// The pixel residuals' J^T J at `current` (no loss: the data's information), for the covariance.
std::optional<Linearization> Linearize(const std::vector<Sim3Observation>& observations,
                                       const std::vector<int>& inliers, const geom::Sim3& current,
                                       const Sim3ReprojectionOptions& options) {
  RefitProblem refit(observations, inliers, current, options);
  ceres::Problem::EvaluateOptions evaluate;
  evaluate.residual_blocks = refit.pixel_blocks;
  evaluate.apply_loss_function = false;
  evaluate.num_threads = 1;
  std::vector<double> residuals;
  ceres::CRSMatrix jacobian;
  if (!refit.problem.Evaluate(evaluate, nullptr, &residuals, nullptr, &jacobian)) {
    return std::nullopt;
  }
  Linearization at;
  for (double r : residuals) at.sum_squared_px += r * r;
  // With a held scale the Jacobian has 6 columns (the tangent space); the scale's row stays zero.
  Eigen::MatrixXd j = Eigen::MatrixXd::Zero(jacobian.num_rows, kNumParams);
  for (int row = 0; row < jacobian.num_rows; ++row) {
    for (int k = jacobian.rows[static_cast<size_t>(row)];
         k < jacobian.rows[static_cast<size_t>(row) + 1]; ++k) {
      j(row, jacobian.cols[static_cast<size_t>(k)]) = jacobian.values[static_cast<size_t>(k)];
    }
  }
  at.information_px = j.transpose() * j;
  return at;
}

double Median(std::vector<double> values) {
  if (values.empty()) return 0.0;
  const size_t mid = values.size() / 2;
  std::nth_element(values.begin(), values.begin() + static_cast<std::ptrdiff_t>(mid), values.end());
  return values[mid];
}

// Largest standard deviation along any axis of a 3x3 block of a covariance.
double LargestStddev(const Eigen::Matrix3d& covariance) {
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> solver(covariance);
  return std::sqrt(std::max(0.0, solver.eigenvalues().maxCoeff()));
}

void FillStatistics(const std::vector<Sim3Observation>& observations,
                    const Sim3ReprojectionOptions& options, Sim3ReprojectionResult* result) {
  std::vector<double> residuals;
  double sum = 0.0;
  for (int i : result->inliers) {
    const double r = ResidualPx(observations[static_cast<size_t>(i)], result->sfm_from_scan);
    residuals.push_back(r);
    sum += r * r;
  }
  const size_t n = residuals.size();
  result->residual_rms_px = n > 0 ? std::sqrt(sum / static_cast<double>(n)) : 0.0;
  result->residual_median_px = Median(residuals);

  const std::optional<Linearization> at =
      Linearize(observations, result->inliers, result->sfm_from_scan, options);
  const double inf = std::numeric_limits<double>::infinity();
  const int dof = 2 * static_cast<int>(n) - kNumParams;
  if (!at || dof <= 0) {
    result->scale_stddev = result->rotation_stddev_deg = result->translation_stddev = inf;
    return;
  }
  // The pixel noise the residuals imply, then the data-only and the data-plus-prior covariances.
  const double variance = std::max(at->sum_squared_px / dof, 1e-12);
  const Eigen::Matrix<double, kNumParams, kNumParams> data = at->information_px / variance;
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix<double, kNumParams, kNumParams>> eigen(data);
  const double largest = eigen.eigenvalues().maxCoeff();
  if (eigen.eigenvalues().minCoeff() > 1e-12 * largest) {
    const Eigen::Matrix<double, kNumParams, kNumParams> covariance = data.inverse();
    result->scale_stddev = result->sfm_from_scan.scale * std::sqrt(std::max(0.0, covariance(6, 6)));
  } else {
    result->scale_stddev = inf;
  }
  Eigen::Matrix<double, kNumParams, kNumParams> with_prior = data;
  if (options.scale_prior_sigma > 0.0) {
    with_prior(6, 6) += 1.0 / (options.scale_prior_sigma * options.scale_prior_sigma);
  } else {
    with_prior(6, 6) += 1e12 * std::max(largest, 1.0);  // held
  }
  const Eigen::FullPivLU<Eigen::Matrix<double, kNumParams, kNumParams>> lu(with_prior);
  if (!lu.isInvertible()) {
    result->rotation_stddev_deg = result->translation_stddev = inf;
    return;
  }
  const Eigen::Matrix<double, kNumParams, kNumParams> covariance = lu.inverse();
  result->rotation_stddev_deg = LargestStddev(covariance.block<3, 3>(0, 0)) * 180.0 / M_PI;
  result->translation_stddev = LargestStddev(covariance.block<3, 3>(3, 3));
}

bool Finite(const Eigen::Vector3d& v) { return v.allFinite(); }

}  // namespace

void Sim3ReprojectionOptions::Check() const {
  auto fail = [](const std::string& what) {
    throw std::invalid_argument("Sim3ReprojectionOptions: " + what);
  };
  if (inlier_thresholds_px.empty()) fail("inlier_thresholds_px is empty");
  for (size_t i = 0; i < inlier_thresholds_px.size(); ++i) {
    const double t = inlier_thresholds_px[i];
    if (!(std::isfinite(t) && t > 0.0)) fail("inlier thresholds must be finite and > 0");
    if (i > 0 && !(t < inlier_thresholds_px[i - 1])) {
      fail("inlier_thresholds_px must decrease (widest first)");
    }
  }
  if (!(std::isfinite(huber_px) && huber_px > 0.0)) fail("huber_px must be finite and > 0");
  if (!(std::isfinite(scale_prior) && scale_prior > 0.0)) {
    fail("scale_prior must be finite and > 0");
  }
  if (!std::isfinite(scale_prior_sigma)) fail("scale_prior_sigma must be finite");
  if (max_refits_per_threshold < 1 || max_num_iterations < 1) {
    fail("max_refits_per_threshold and max_num_iterations must be >= 1");
  }
  if (min_inliers < 4) fail("min_inliers must be >= 4 (7 parameters, 2 equations each)");
}

const char* ToString(Sim3ReprojectionStatus status) {
  switch (status) {
    case Sim3ReprojectionStatus::kSuccess:
      return "success";
    case Sim3ReprojectionStatus::kTooFewInliers:
      return "too few reprojection inliers";
    case Sim3ReprojectionStatus::kNoConvergence:
      return "no usable step";
  }
  return "unknown";
}

std::string Sim3ReprojectionResult::Summary() const {
  return fmt::format(
      "{}: {} inliers, reprojection rms {:.2f} px, median {:.2f} px, scale {:.5f} +- {:.5f} "
      "(data), rotation +- {:.3f} deg, translation +- {:.4f}, {} refits",
      ToString(status), inliers.size(), residual_rms_px, residual_median_px, sfm_from_scan.scale,
      scale_stddev, rotation_stddev_deg, translation_stddev, num_refits);
}

Sim3ReprojectionResult RefineSim3ByReprojection(const std::vector<Sim3Observation>& observations,
                                                const geom::Sim3& initial,
                                                const Sim3ReprojectionOptions& options) {
  options.Check();
  for (const Sim3Observation& o : observations) {
    if (o.camera == nullptr || !o.camera->IsValid()) {
      throw std::invalid_argument("RefineSim3ByReprojection: an observation has no valid camera");
    }
    if (!o.xy.allFinite() || !Finite(o.point_in_scan) || !Finite(o.cam_from_sfm.translation) ||
        !o.cam_from_sfm.rotation.coeffs().allFinite()) {
      throw std::invalid_argument("RefineSim3ByReprojection: a non-finite observation");
    }
  }
  if (!(std::isfinite(initial.scale) && initial.scale > 0.0) || !Finite(initial.translation) ||
      !initial.rotation.coeffs().allFinite()) {
    throw std::invalid_argument("RefineSim3ByReprojection: a non-finite or non-positive start");
  }

  Sim3ReprojectionResult result;
  result.sfm_from_scan = initial;
  result.sfm_from_scan.rotation.normalize();
  std::vector<int> previous;
  for (double threshold : options.inlier_thresholds_px) {
    for (int k = 0; k < options.max_refits_per_threshold; ++k) {
      std::vector<int> inliers = Select(observations, result.sfm_from_scan, threshold);
      if (static_cast<int>(inliers.size()) < options.min_inliers) {
        result.status = Sim3ReprojectionStatus::kTooFewInliers;
        result.inliers = std::move(inliers);
        FillStatistics(observations, options, &result);
        return result;
      }
      if (k > 0 && inliers == previous) break;
      const std::optional<geom::Sim3> refit =
          Refine(observations, inliers, result.sfm_from_scan, options);
      if (!refit) {
        result.status = Sim3ReprojectionStatus::kNoConvergence;
        result.inliers = std::move(inliers);
        FillStatistics(observations, options, &result);
        return result;
      }
      result.sfm_from_scan = *refit;
      ++result.num_refits;
      previous = std::move(inliers);
    }
  }
  result.inliers = Select(observations, result.sfm_from_scan, options.inlier_thresholds_px.back());
  result.status = static_cast<int>(result.inliers.size()) >= options.min_inliers
                      ? Sim3ReprojectionStatus::kSuccess
                      : Sim3ReprojectionStatus::kTooFewInliers;
  FillStatistics(observations, options, &result);
  return result;
}

}  // namespace scanmerge::optimize
