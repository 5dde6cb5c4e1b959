#include "optimize/generalized_ba.h"

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <memory>
#include <stdexcept>
#include <unordered_map>
#include <unordered_set>

#include <ceres/ceres.h>
#include <fmt/format.h>

#include "geom/progress.h"

namespace scanmerge::optimize {
namespace {

using geom::kMaxCameraParams;

// (C - C_0) / sigma for the centre C = -R^T t of a cam_from_world pose.
class CameraCenterPriorCost {
 public:
  CameraCenterPriorCost(const Eigen::Vector3d& center, double sigma)
      : center_(center), sigma_(sigma) {}
  static ceres::CostFunction* Create(const Eigen::Vector3d& center, double sigma) {
    return new ceres::AutoDiffCostFunction<CameraCenterPriorCost, 3, 4, 3>(
        new CameraCenterPriorCost(center, sigma));
  }
  template <typename T>
  bool operator()(const T* rotation, const T* translation, T* residual) const {
    const Eigen::Map<const Eigen::Quaternion<T>> q(rotation);
    const Eigen::Map<const Eigen::Matrix<T, 3, 1>> t(translation);
    const Eigen::Matrix<T, 3, 1> c = -(q.conjugate() * t);
    for (int i = 0; i < 3; ++i) residual[i] = (c[i] - T(center_[i])) / T(sigma_);
    return true;
  }

 private:
  Eigen::Vector3d center_;
  double sigma_;
};

// 2 vec(q q_0^-1) / sigma: the rotation's angle-axis offset from q_0 (small angles), radians.
class CameraRotationPriorCost {
 public:
  CameraRotationPriorCost(const Eigen::Quaterniond& rotation, double sigma)
      : inverse_(rotation.conjugate()), sigma_(sigma) {}
  static ceres::CostFunction* Create(const Eigen::Quaterniond& rotation, double sigma) {
    return new ceres::AutoDiffCostFunction<CameraRotationPriorCost, 3, 4>(
        new CameraRotationPriorCost(rotation, sigma));
  }
  template <typename T>
  bool operator()(const T* rotation, T* residual) const {
    const Eigen::Map<const Eigen::Quaternion<T>> q(rotation);
    const Eigen::Quaternion<T> offset = q * inverse_.cast<T>();
    const T sign = offset.w() < T(0) ? T(-1) : T(1);
    for (int i = 0; i < 3; ++i) residual[i] = T(2) * sign * offset.vec()[i] / T(sigma_);
    return true;
  }

 private:
  Eigen::Quaterniond inverse_;
  double sigma_;
};

// E_R: a pixel against the projection of X_k by camera j; intrinsics are constants of the functor.
class ReprojectionCost {
 public:
  ReprojectionCost(const geom::Camera& camera, const Eigen::Vector2d& xy, double sigma)
      : model_(camera.model), xy_(xy), inv_sigma_(1.0 / sigma) {
    std::copy(camera.params.begin(), camera.params.end(), params_.begin());
  }

  static ceres::CostFunction* Create(const geom::Camera& camera, const Eigen::Vector2d& xy,
                                     double sigma) {
    return new ceres::AutoDiffCostFunction<ReprojectionCost, 2, 4, 3, 3>(
        new ReprojectionCost(camera, xy, sigma));
  }

  template <typename T>
  bool operator()(const T* cam_from_world_q, const T* cam_from_world_t, const T* point,
                  T* residual) const {
    const Eigen::Map<const Eigen::Quaternion<T>> rotation(cam_from_world_q);
    const Eigen::Map<const Eigen::Matrix<T, 3, 1>> translation(cam_from_world_t);
    const Eigen::Map<const Eigen::Matrix<T, 3, 1>> x_world(point);
    const Eigen::Matrix<T, 3, 1> x_cam = rotation * x_world + translation;
    // A step that puts the point behind the camera is rejected, never projected through z = 0.
    if (!(x_cam.z() > T(0))) return false;
    std::array<T, kMaxCameraParams> params;
    for (int i = 0; i < kMaxCameraParams; ++i) params[i] = T(params_[i]);
    T px = T(0), py = T(0);
    geom::ImgFromCam(model_, params.data(), x_cam.x(), x_cam.y(), x_cam.z(), &px, &py);
    residual[0] = (px - T(xy_.x())) * T(inv_sigma_);
    residual[1] = (py - T(xy_.y())) * T(inv_sigma_);
    return true;
  }

 private:
  geom::CameraModel model_;
  std::array<double, kMaxCameraParams> params_{};
  Eigen::Vector2d xy_;
  double inv_sigma_;
};

// E_S: the SfM point mapped into the scan frame against the laser point, in metres / sigma.
class SpaceCost {
 public:
  SpaceCost(const Eigen::Vector3d& point_in_scan, double sigma)
      : point_in_scan_(point_in_scan), inv_sigma_(1.0 / sigma) {}

  static ceres::CostFunction* Create(const Eigen::Vector3d& point_in_scan, double sigma) {
    return new ceres::AutoDiffCostFunction<SpaceCost, 3, 4, 3, 1, 3>(
        new SpaceCost(point_in_scan, sigma));
  }

  template <typename T>
  bool operator()(const T* sfm_from_scan_q, const T* sfm_from_scan_t, const T* scale,
                  const T* point, T* residual) const {
    const Eigen::Map<const Eigen::Quaternion<T>> rotation(sfm_from_scan_q);
    const Eigen::Map<const Eigen::Matrix<T, 3, 1>> translation(sfm_from_scan_t);
    const Eigen::Map<const Eigen::Matrix<T, 3, 1>> x_sfm(point);
    if (!(scale[0] > T(0))) return false;
    const Eigen::Matrix<T, 3, 1> x_scan = (rotation.conjugate() * (x_sfm - translation)) / scale[0];
    for (int i = 0; i < 3; ++i) {
      residual[i] = (x_scan[i] - T(point_in_scan_[i])) * T(inv_sigma_);
    }
    return true;
  }

 private:
  Eigen::Vector3d point_in_scan_;
  double inv_sigma_;
};

void Require(bool condition, const std::string& what) {
  if (!condition) throw std::invalid_argument("RunGeneralizedBundleAdjustment: " + what);
}

bool SparseSchurAvailable() {
  return ceres::IsSparseLinearAlgebraLibraryTypeAvailable(ceres::SUITE_SPARSE) ||
         ceres::IsSparseLinearAlgebraLibraryTypeAvailable(ceres::EIGEN_SPARSE);
}

// Twice Ceres' cost (which is 1/2 sum rho) over the given blocks: the paper's sum of rho(E).
double SumOfRho(ceres::Problem* problem, const std::vector<ceres::ResidualBlockId>& blocks) {
  if (blocks.empty()) return 0.0;
  ceres::Problem::EvaluateOptions evaluate;
  evaluate.residual_blocks = blocks;
  evaluate.apply_loss_function = true;
  evaluate.num_threads = 1;
  double cost = 0.0;
  if (!problem->Evaluate(evaluate, &cost, nullptr, nullptr, nullptr)) {
    throw std::runtime_error("RunGeneralizedBundleAdjustment: a term could not be evaluated");
  }
  return 2.0 * cost;
}

// One progress step per Ceres iteration.
class ProgressCallback : public ceres::IterationCallback {
 public:
  explicit ProgressCallback(geom::Progress* progress) : progress_(progress) {}
  ceres::CallbackReturnType operator()(const ceres::IterationSummary& summary) override {
    if (summary.iteration > 0) progress_->Add();
    return ceres::SOLVER_CONTINUE;
  }

 private:
  geom::Progress* progress_;
};

struct Observation {
  geom::Image* image;
  const geom::Camera* camera;
  Eigen::Vector2d xy;
};

}  // namespace

const char* ToString(LinearSolver solver) {
  switch (solver) {
    case LinearSolver::kAuto:
      return "auto";
    case LinearSolver::kDenseSchur:
      return "dense_schur";
    case LinearSolver::kSparseSchur:
      return "sparse_schur";
    case LinearSolver::kIterativeSchur:
      return "iterative_schur";
  }
  return "?";
}

void GeneralizedBaOptions::Check() const {
  auto check = [](bool ok, const char* what) {
    if (!ok) throw std::invalid_argument(std::string("GeneralizedBaOptions: ") + what);
  };
  check(std::isfinite(omega), "omega must be finite (negative: by Eq. cost)");
  check(std::isfinite(cost_ratio) && cost_ratio > 0.0, "cost_ratio must be > 0");
  check(std::isfinite(huber_delta) && huber_delta > 0.0, "huber_delta must be > 0");
  check(std::isfinite(reprojection_sigma_px) && reprojection_sigma_px > 0.0,
        "reprojection_sigma_px must be > 0");
  check(std::isfinite(space_sigma_base) && space_sigma_base > 0.0, "space_sigma_base must be > 0");
  check(std::isfinite(space_sigma_per_metre) && space_sigma_per_metre >= 0.0,
        "space_sigma_per_metre must be >= 0");
  check(std::isfinite(camera_center_sigma) && camera_center_sigma >= 0.0,
        "camera_center_sigma must be >= 0");
  check(std::isfinite(camera_rotation_sigma_deg) && camera_rotation_sigma_deg >= 0.0,
        "camera_rotation_sigma_deg must be >= 0");
  check(min_camera_observations >= 0, "min_camera_observations must be >= 0");
  check(max_num_iterations >= 0, "max_num_iterations must be >= 0");
  check(std::isfinite(function_tolerance) && function_tolerance >= 0.0 &&
            std::isfinite(gradient_tolerance) && gradient_tolerance >= 0.0 &&
            std::isfinite(parameter_tolerance) && parameter_tolerance >= 0.0,
        "tolerances must be >= 0");
  check(max_images_dense_schur >= 0 && max_images_sparse_schur >= 0, "image limits must be >= 0");
  check(num_threads >= 1, "num_threads must be >= 1");
}

LinearSolver ChooseLinearSolver(const GeneralizedBaOptions& options, int num_images) {
  LinearSolver solver = options.linear_solver;
  if (solver == LinearSolver::kAuto) {
    if (num_images <= options.max_images_dense_schur) {
      solver = LinearSolver::kDenseSchur;
    } else if (num_images <= options.max_images_sparse_schur) {
      solver = LinearSolver::kSparseSchur;
    } else {
      solver = LinearSolver::kIterativeSchur;
    }
  }
  if (solver == LinearSolver::kSparseSchur && !SparseSchurAvailable()) {
    solver = LinearSolver::kIterativeSchur;
  }
  return solver;
}

std::string GeneralizedBaSummary::BriefReport() const {
  return fmt::format(
      "GBA: {} cameras, {} points, {} observations, {} ground + {} aerial space terms ({} mesh "
      "points); omega {:.4g} (C_S/C_R {:.3g}); cost R {:.6g} -> {:.6g}, S^G {:.6g} -> {:.6g}, "
      "S^A {:.6g} -> {:.6g}; scale {:.6f}; {} iterations, {:.3f} s ({}), {}",
      num_images, num_points, num_observations, num_ground, num_aerial, num_mesh_points, omega,
      initial_cost_ratio, initial.reprojection, final.reprojection, initial.ground, final.ground,
      initial.aerial, final.aerial, scale, num_iterations, seconds, linear_solver,
      converged ? "converged" : termination);
}

Eigen::Vector3d SpaceResidual(const geom::Sim3& sfm_from_scan, const Eigen::Vector3d& point_in_sfm,
                              const Eigen::Vector3d& point_in_scan) {
  return (sfm_from_scan.rotation.conjugate() * (point_in_sfm - sfm_from_scan.translation)) /
             sfm_from_scan.scale -
         point_in_scan;
}

GeneralizedBaSummary RunGeneralizedBundleAdjustment(
    const GeneralizedBaOptions& options, std::span<const SpaceCorrespondence> correspondences,
    geom::Reconstruction* model, std::vector<geom::Sim3>* sfm_from_scan) {
  const auto start = std::chrono::steady_clock::now();
  options.Check();
  Require(model != nullptr && sfm_from_scan != nullptr, "null model or scans");
  std::vector<geom::Sim3>& scans = *sfm_from_scan;
  for (const geom::Sim3& scan : scans) {
    Require(std::isfinite(scan.scale) && scan.scale > 0.0 && scan.translation.allFinite() &&
                scan.rotation.coeffs().allFinite(),
            "a scan's sfm_from_scan is not finite with scale > 0");
    if (options.refine_scans) {
      Require(std::abs(scan.scale - scans.front().scale) <= 1e-12 * scans.front().scale,
              "refined scans must share one scale");
    }
  }
  const bool omega_zero = options.omega == 0.0;
  const bool scans_free = options.refine_scans && !omega_zero;

  // Which points carry a laser term, and checks of every correspondence.
  std::unordered_set<uint64_t> laser_points;
  int num_mesh_hits = 0;
  for (const SpaceCorrespondence& c : correspondences) {
    Require(c.scan >= 0 && c.scan < static_cast<int>(scans.size()),
            "correspondence names scan " + std::to_string(c.scan) + " of " +
                std::to_string(scans.size()));
    Require(c.point_in_scan.allFinite() && std::isfinite(c.range) && c.range >= 0.0,
            "a correspondence has a non-finite laser point or range");
    if (c.point3D_id == geom::kInvalidPoint3DId) {
      Require(model->images.Contains(c.image_id),
              "a mesh hit names image " + std::to_string(c.image_id) + ", not in the model");
      Require(c.point_in_sfm.allFinite() && c.xy_captured.allFinite(),
              "a mesh hit has a non-finite point or pixel");
      ++num_mesh_hits;
    } else {
      Require(
          model->points3D.Contains(c.point3D_id),
          "a correspondence names point3D " + std::to_string(c.point3D_id) + ", not in the model");
      laser_points.insert(c.point3D_id);
    }
  }

  ceres::Problem::Options problem_options;
  problem_options.loss_function_ownership = ceres::TAKE_OWNERSHIP;
  ceres::Problem problem(problem_options);
  ceres::LossFunction* reprojection_loss = new ceres::HuberLoss(options.huber_delta);
  // Holds the plain Huber loss while the unweighted sums are taken, omega * Huber for the solve.
  auto* space_loss = new ceres::LossFunctionWrapper(new ceres::HuberLoss(options.huber_delta),
                                                    ceres::TAKE_OWNERSHIP);
  std::vector<ceres::ResidualBlockId> reprojection_blocks, ground_blocks, aerial_blocks;
  GeneralizedBaSummary summary;

  // Reprojection terms: every observation in front of its camera of a point seen twice or tied to
  // a laser point.
  std::unordered_map<uint32_t, int> observations_per_image;
  std::vector<double*> point_blocks;
  std::vector<Observation> observations;
  for (geom::Point3D& point : model->points3D) {
    Require(point.xyz.allFinite(), "point3D " + std::to_string(point.point3D_id) + " not finite");
    observations.clear();
    for (const geom::TrackElement& element : point.track) {
      geom::Image* image = model->images.Find(element.image_id);
      Require(image != nullptr && element.point2D_idx < image->points2D.size(),
              "the track of point3D " + std::to_string(point.point3D_id) + " dangles");
      const geom::Camera* camera = model->cameras.Find(image->camera_id);
      Require(camera != nullptr && camera->IsValid() &&
                  camera->params.size() <= static_cast<size_t>(kMaxCameraParams),
              "image " + std::to_string(image->image_id) + " has no valid camera");
      const Eigen::Vector2d& xy = image->points2D[element.point2D_idx].xy;
      if ((image->cam_from_world * point.xyz).z() <= 0.0 || !xy.allFinite()) {
        ++summary.num_skipped_observations;
        continue;
      }
      observations.push_back({image, camera, xy});
    }
    const bool tied = laser_points.count(point.point3D_id) != 0;
    if (observations.size() < 2 && !tied) {
      summary.num_skipped_observations += static_cast<int>(observations.size());
      continue;
    }
    for (const Observation& o : observations) {
      reprojection_blocks.push_back(problem.AddResidualBlock(
          ReprojectionCost::Create(*o.camera, o.xy, options.reprojection_sigma_px),
          reprojection_loss, o.image->cam_from_world.rotation.coeffs().data(),
          o.image->cam_from_world.translation.data(), point.xyz.data()));
      ++observations_per_image[o.image->image_id];
    }
    if (!problem.HasParameterBlock(point.xyz.data()))
      problem.AddParameterBlock(point.xyz.data(), 3);
    point_blocks.push_back(point.xyz.data());
  }
  summary.num_points = static_cast<int>(point_blocks.size());
  summary.num_observations = static_cast<int>(reprojection_blocks.size());

  // Scan parameters: the shared scale (or each held scan's own), rotation and translation.
  double shared_scale = scans.empty() ? 1.0 : scans.front().scale;
  std::vector<double> held_scales;
  for (const geom::Sim3& scan : scans) held_scales.push_back(scan.scale);
  auto scale_of = [&](int scan) {
    return options.refine_scans ? &shared_scale : &held_scales[scan];
  };

  // Space terms; mesh hits get a new point with their one observation (none for a plain BA, where
  // they would carry nothing).
  std::vector<Eigen::Vector3d> mesh_points;
  mesh_points.reserve(num_mesh_hits);
  for (const SpaceCorrespondence& c : correspondences) {
    double* point = nullptr;
    if (c.point3D_id == geom::kInvalidPoint3DId) {
      if (omega_zero) continue;
      geom::Image* image = model->images.Find(c.image_id);
      const geom::Camera* camera = model->cameras.Find(image->camera_id);
      Require(camera != nullptr && camera->IsValid(),
              "image " + std::to_string(c.image_id) + " has no valid camera");
      const Eigen::Vector3d initial = scans[c.scan] * c.point_in_scan;
      if ((image->cam_from_world * initial).z() <= 0.0) {
        ++summary.num_skipped_observations;
        continue;
      }
      mesh_points.push_back(initial);
      point = mesh_points.back().data();
      reprojection_blocks.push_back(problem.AddResidualBlock(
          ReprojectionCost::Create(*camera, c.xy_captured, options.reprojection_sigma_px),
          reprojection_loss, image->cam_from_world.rotation.coeffs().data(),
          image->cam_from_world.translation.data(), point));
      ++observations_per_image[image->image_id];
      point_blocks.push_back(point);
      ++summary.num_mesh_points;
    } else {
      point = model->points3D.Find(c.point3D_id)->xyz.data();
    }
    geom::Sim3& scan = scans[c.scan];
    const double sigma = options.space_sigma_base + options.space_sigma_per_metre * c.range;
    const ceres::ResidualBlockId id = problem.AddResidualBlock(
        SpaceCost::Create(c.point_in_scan, sigma), space_loss, scan.rotation.coeffs().data(),
        scan.translation.data(), scale_of(c.scan), point);
    if (c.kind == SpaceTermKind::kGround) {
      ground_blocks.push_back(id);
    } else {
      aerial_blocks.push_back(id);
    }
  }
  summary.num_ground = static_cast<int>(ground_blocks.size());
  summary.num_aerial = static_cast<int>(aerial_blocks.size());

  // Manifolds and what is held.
  for (geom::Image& image : model->images) {
    double* q = image.cam_from_world.rotation.coeffs().data();
    if (!problem.HasParameterBlock(q)) continue;
    Require(image.cam_from_world.rotation.coeffs().allFinite() &&
                image.cam_from_world.translation.allFinite(),
            "image " + std::to_string(image.image_id) + " has a non-finite pose");
    problem.SetManifold(q, new ceres::EigenQuaternionManifold);
    if (observations_per_image[image.image_id] < options.min_camera_observations) {
      problem.SetParameterBlockConstant(q);
      problem.SetParameterBlockConstant(image.cam_from_world.translation.data());
    }
    if (options.camera_center_sigma > 0.0) {
      problem.AddResidualBlock(
          CameraCenterPriorCost::Create(image.cam_from_world.Origin(), options.camera_center_sigma),
          nullptr, q, image.cam_from_world.translation.data());
    }
    if (options.camera_rotation_sigma_deg > 0.0) {
      problem.AddResidualBlock(
          CameraRotationPriorCost::Create(image.cam_from_world.rotation,
                                          options.camera_rotation_sigma_deg * M_PI / 180.0),
          nullptr, q);
    }
    ++summary.num_images;
  }
  for (geom::Sim3& scan : scans) {
    double* q = scan.rotation.coeffs().data();
    if (!problem.HasParameterBlock(q)) continue;
    problem.SetManifold(q, new ceres::EigenQuaternionManifold);
    if (!scans_free) {
      problem.SetParameterBlockConstant(q);
      problem.SetParameterBlockConstant(scan.translation.data());
    }
  }
  for (double& scale : held_scales) {
    if (problem.HasParameterBlock(&scale)) problem.SetParameterBlockConstant(&scale);
  }
  if (problem.HasParameterBlock(&shared_scale)) {
    problem.SetParameterLowerBound(&shared_scale, 0, 1e-12 * shared_scale);
    if (!scans_free) problem.SetParameterBlockConstant(&shared_scale);
  }

  // The gauge: unless held scans fix it, hold the best-observed camera and the scale coordinate of
  // the camera farthest from it.
  const bool scans_fix_gauge =
      !scans_free && !omega_zero && (!ground_blocks.empty() || !aerial_blocks.empty());
  if (!scans_fix_gauge) {
    geom::Image* anchor = nullptr;
    int most = -1;
    for (geom::Image& image : model->images) {
      auto it = observations_per_image.find(image.image_id);
      if (it != observations_per_image.end() && it->second > most) {
        most = it->second;
        anchor = &image;
      }
    }
    if (anchor != nullptr) {
      problem.SetParameterBlockConstant(anchor->cam_from_world.rotation.coeffs().data());
      problem.SetParameterBlockConstant(anchor->cam_from_world.translation.data());
      const Eigen::Vector3d anchor_centre = anchor->cam_from_world.Origin();
      geom::Image* second = nullptr;
      double farthest = 0.0;
      for (geom::Image& image : model->images) {
        if (&image == anchor || observations_per_image.count(image.image_id) == 0) continue;
        const double d = (image.cam_from_world.Origin() - anchor_centre).norm();
        if (d > farthest) {
          farthest = d;
          second = &image;
        }
      }
      if (second != nullptr) {
        // Scaling the SfM about the anchor's centre by c moves t_2 by (c - 1) R_2 (C_1 - C_2):
        // hold the coordinate that moves most.
        const Eigen::Vector3d moves =
            second->cam_from_world.rotation * (anchor_centre - second->cam_from_world.Origin());
        int axis = 0;
        moves.cwiseAbs().maxCoeff(&axis);
        problem.SetManifold(second->cam_from_world.translation.data(),
                            new ceres::SubsetManifold(3, {axis}));
      } else if (problem.HasParameterBlock(&shared_scale)) {
        problem.SetParameterBlockConstant(&shared_scale);  // one camera cannot fix the scale
      }
    }
  }

  summary.initial.reprojection = SumOfRho(&problem, reprojection_blocks);
  summary.initial.ground = SumOfRho(&problem, ground_blocks);
  summary.initial.aerial = SumOfRho(&problem, aerial_blocks);
  if (options.omega >= 0.0) {
    summary.omega = options.omega;
  } else if (summary.initial.space() > 0.0 && summary.initial.reprojection > 0.0) {
    summary.omega = options.cost_ratio * summary.initial.reprojection / summary.initial.space();
  } else {
    summary.omega = 1.0;  // nothing to balance
  }
  summary.initial_cost_ratio =
      summary.initial.reprojection > 0.0
          ? summary.omega * summary.initial.space() / summary.initial.reprojection
          : 0.0;
  space_loss->Reset(new ceres::ScaledLoss(new ceres::HuberLoss(options.huber_delta), summary.omega,
                                          ceres::TAKE_OWNERSHIP),
                    ceres::TAKE_OWNERSHIP);

  ceres::Solver::Options solver_options;
  solver_options.minimizer_type = ceres::TRUST_REGION;
  solver_options.trust_region_strategy_type = ceres::LEVENBERG_MARQUARDT;
  solver_options.max_num_iterations = options.max_num_iterations;
  solver_options.function_tolerance = options.function_tolerance;
  solver_options.gradient_tolerance = options.gradient_tolerance;
  solver_options.parameter_tolerance = options.parameter_tolerance;
  solver_options.num_threads = options.num_threads;
  solver_options.logging_type = ceres::SILENT;
  std::unique_ptr<geom::Progress> progress;
  std::unique_ptr<ProgressCallback> callback;
  if (options.show_progress) {
    progress = std::make_unique<geom::Progress>("merge: bundle adjustment",
                                                std::max(1, options.max_num_iterations));
    callback = std::make_unique<ProgressCallback>(progress.get());
    solver_options.callbacks.push_back(callback.get());
  }
  const LinearSolver solver = ChooseLinearSolver(options, summary.num_images);
  summary.linear_solver = ToString(solver);
  switch (solver) {
    case LinearSolver::kAuto:
    case LinearSolver::kDenseSchur:
      solver_options.linear_solver_type = ceres::DENSE_SCHUR;
      break;
    case LinearSolver::kSparseSchur:
      solver_options.linear_solver_type = ceres::SPARSE_SCHUR;
      solver_options.sparse_linear_algebra_library_type =
          ceres::IsSparseLinearAlgebraLibraryTypeAvailable(ceres::SUITE_SPARSE)
              ? ceres::SUITE_SPARSE
              : ceres::EIGEN_SPARSE;
      break;
    case LinearSolver::kIterativeSchur:
      solver_options.linear_solver_type = ceres::ITERATIVE_SCHUR;
      solver_options.preconditioner_type = ceres::SCHUR_JACOBI;
      break;
  }
  // Points are eliminated first (the Schur complement); everything else is the reduced system.
  auto ordering = std::make_shared<ceres::ParameterBlockOrdering>();
  std::vector<double*> all_blocks;
  problem.GetParameterBlocks(&all_blocks);
  const std::unordered_set<double*> eliminated(point_blocks.begin(), point_blocks.end());
  for (double* block : all_blocks)
    ordering->AddElementToGroup(block, eliminated.count(block) ? 0 : 1);
  solver_options.linear_solver_ordering = ordering;

  if (problem.NumResidualBlocks() > 0) {
    ceres::Solver::Summary ceres_summary;
    ceres::Solve(solver_options, &problem, &ceres_summary);
    summary.num_iterations =
        ceres_summary.num_successful_steps + ceres_summary.num_unsuccessful_steps;
    summary.seconds_per_iteration =
        summary.num_iterations > 0
            ? ceres_summary.minimizer_time_in_seconds / summary.num_iterations
            : 0.0;
    if (progress) progress->Finish();
    summary.converged = ceres_summary.termination_type == ceres::CONVERGENCE;
    summary.termination = ceres_summary.message;
    if (!ceres_summary.IsSolutionUsable()) {
      throw std::runtime_error("RunGeneralizedBundleAdjustment: Ceres failed: " +
                               ceres_summary.message);
    }
  } else {
    summary.converged = true;
    summary.termination = "no terms";
  }

  space_loss->Reset(new ceres::HuberLoss(options.huber_delta), ceres::TAKE_OWNERSHIP);
  summary.final.reprojection = SumOfRho(&problem, reprojection_blocks);
  summary.final.ground = SumOfRho(&problem, ground_blocks);
  summary.final.aerial = SumOfRho(&problem, aerial_blocks);

  for (geom::Image& image : model->images) image.cam_from_world.rotation.normalize();
  for (size_t i = 0; i < scans.size(); ++i) {
    scans[i].rotation.normalize();
    scans[i].scale = options.refine_scans ? shared_scale : held_scales[i];
  }
  summary.scale = scans.empty() ? shared_scale : scans.front().scale;
  summary.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return summary;
}

}  // namespace scanmerge::optimize
