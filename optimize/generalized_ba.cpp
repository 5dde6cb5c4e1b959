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

// (C - C_0) / sigma for a station's shared centre C.
class StationCenterPriorCost {
 public:
  StationCenterPriorCost(const Eigen::Vector3d& center, double sigma)
      : center_(center), sigma_(sigma) {}
  static ceres::CostFunction* Create(const Eigen::Vector3d& center, double sigma) {
    return new ceres::AutoDiffCostFunction<StationCenterPriorCost, 3, 3>(
        new StationCenterPriorCost(center, sigma));
  }
  template <typename T>
  bool operator()(const T* center, T* residual) const {
    for (int i = 0; i < 3; ++i) residual[i] = (center[i] - T(center_[i])) / T(sigma_);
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
// The pose is cam_from_world (q, t), x_cam = q X + t, or, for an image of a station, its rotation
// and the station's centre C, x_cam = q (X - C).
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
    return Project(Eigen::Matrix<T, 3, 1>(rotation * x_world + translation), residual);
  }

 protected:
  template <typename T>
  bool Project(const Eigen::Matrix<T, 3, 1>& x_cam, T* residual) const {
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

// The same for an image of a station: its rotation and the station's centre C, the image's own
// centre C + offset (the offset, its input centre's from the station's, held).
class StationReprojectionCost : public ReprojectionCost {
 public:
  StationReprojectionCost(const geom::Camera& camera, const Eigen::Vector2d& xy, double sigma,
                          const Eigen::Vector3d& offset)
      : ReprojectionCost(camera, xy, sigma), offset_(offset) {}

  static ceres::CostFunction* Create(const geom::Camera& camera, const Eigen::Vector2d& xy,
                                     double sigma, const Eigen::Vector3d& offset) {
    return new ceres::AutoDiffCostFunction<StationReprojectionCost, 2, 4, 3, 3>(
        new StationReprojectionCost(camera, xy, sigma, offset));
  }

  template <typename T>
  bool operator()(const T* cam_from_world_q, const T* station_center, const T* point,
                  T* residual) const {
    const Eigen::Map<const Eigen::Quaternion<T>> rotation(cam_from_world_q);
    const Eigen::Map<const Eigen::Matrix<T, 3, 1>> center(station_center);
    const Eigen::Map<const Eigen::Matrix<T, 3, 1>> x_world(point);
    return Project(Eigen::Matrix<T, 3, 1>(rotation * (x_world - center - offset_.cast<T>())),
                   residual);
  }

 private:
  Eigen::Vector3d offset_;
};

// Groups of two or more images whose centres chain within `tolerance` (union-find over the pairs
// closer than it, found by sorting on x): the stations, each member image's index into them and
// its input centre's offset from the station's mean centre.
struct Stations {
  std::unordered_map<uint32_t, int> of_image;
  std::unordered_map<uint32_t, Eigen::Vector3d> offset_of_image;
  std::vector<Eigen::Vector3d> centers;
};

Stations FindStations(const geom::Reconstruction& model, double tolerance) {
  Stations stations;
  if (!(tolerance > 0.0)) return stations;
  std::vector<const geom::Image*> images;
  for (const geom::Image& image : model.images) images.push_back(&image);
  std::vector<Eigen::Vector3d> centers(images.size());
  for (size_t i = 0; i < images.size(); ++i) centers[i] = images[i]->cam_from_world.Origin();
  std::vector<size_t> order(images.size());
  for (size_t i = 0; i < order.size(); ++i) order[i] = i;
  std::sort(order.begin(), order.end(), [&](size_t a, size_t b) {
    return centers[a].x() != centers[b].x() ? centers[a].x() < centers[b].x() : a < b;
  });
  std::vector<size_t> parent(images.size());
  for (size_t i = 0; i < parent.size(); ++i) parent[i] = i;
  const auto root = [&](size_t i) {
    while (parent[i] != i) i = parent[i] = parent[parent[i]];
    return i;
  };
  for (size_t a = 0; a < order.size(); ++a) {
    for (size_t b = a + 1; b < order.size(); ++b) {
      if (centers[order[b]].x() - centers[order[a]].x() > tolerance) break;
      if ((centers[order[b]] - centers[order[a]]).norm() <= tolerance) {
        const size_t ra = root(order[a]), rb = root(order[b]);
        parent[std::max(ra, rb)] = std::min(ra, rb);
      }
    }
  }
  std::vector<int> size(images.size(), 0);
  for (size_t i = 0; i < images.size(); ++i) ++size[root(i)];
  std::vector<int> station_of_root(images.size(), -1);
  std::vector<int> members;
  for (size_t i = 0; i < images.size(); ++i) {  // model order, so the numbering is deterministic
    const size_t r = root(i);
    if (size[r] < 2) continue;
    if (station_of_root[r] < 0) {
      station_of_root[r] = static_cast<int>(stations.centers.size());
      stations.centers.push_back(Eigen::Vector3d::Zero());
      members.push_back(0);
    }
    const int s = station_of_root[r];
    stations.of_image[images[i]->image_id] = s;
    stations.centers[s] += centers[i];
    ++members[s];
  }
  for (size_t s = 0; s < stations.centers.size(); ++s) stations.centers[s] /= members[s];
  for (size_t i = 0; i < images.size(); ++i) {
    const auto it = stations.of_image.find(images[i]->image_id);
    if (it != stations.of_image.end()) {
      stations.offset_of_image[it->first] = centers[i] - stations.centers[it->second];
    }
  }
  return stations;
}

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
  const geom::Image* image;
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
  check(std::isfinite(space_sigma_match_px) && space_sigma_match_px >= 0.0,
        "space_sigma_match_px must be >= 0");
  check(std::isfinite(camera_center_sigma) && camera_center_sigma >= 0.0,
        "camera_center_sigma must be >= 0");
  check(std::isfinite(camera_rotation_sigma_deg) && camera_rotation_sigma_deg >= 0.0,
        "camera_rotation_sigma_deg must be >= 0");
  check(std::isfinite(station_center_tolerance) && station_center_tolerance >= 0.0,
        "station_center_tolerance must be >= 0");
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
    Require(c.point_in_scan.allFinite() && std::isfinite(c.range) && c.range >= 0.0 &&
                std::isfinite(c.footprint) && c.footprint >= 0.0,
            "a correspondence has a non-finite laser point, range or footprint");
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

  // The losses outlive the problem, which does not own them: Ceres deletes a loss only through a
  // residual block that uses it, and a solve without space terms would leak it.
  ceres::HuberLoss reprojection_loss_function(options.huber_delta);
  ceres::LossFunction* reprojection_loss = &reprojection_loss_function;
  // Holds the plain Huber loss while the unweighted sums are taken, omega * Huber for the solve.
  ceres::LossFunctionWrapper space_loss_function(new ceres::HuberLoss(options.huber_delta),
                                                 ceres::TAKE_OWNERSHIP);
  ceres::LossFunctionWrapper* space_loss = &space_loss_function;
  ceres::Problem::Options problem_options;
  problem_options.loss_function_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
  ceres::Problem problem(problem_options);
  std::vector<ceres::ResidualBlockId> reprojection_blocks, ground_blocks, aerial_blocks;
  GeneralizedBaSummary summary;

  // Stations: one centre block each; an image of a station is posed by its rotation and that
  // centre, its translation block left out of the problem.
  const Stations stations = FindStations(*model, options.station_center_tolerance);
  summary.num_stations = static_cast<int>(stations.centers.size());
  const auto station_of = [&](const geom::Image& image) {
    auto it = stations.of_image.find(image.image_id);
    return it == stations.of_image.end() ? -1 : it->second;
  };

  // The parameters live in two arrays, the points' (eliminated) and the rest, filled in model
  // order: Ceres orders an elimination group's blocks by address, so blocks spread over the
  // model, the scans and this function's locals would be summed in an order that depends on where
  // the allocator put them, and the result would change with it in the last bits.
  const size_t num_images = model->images.size();
  const size_t num_scans = scans.size();
  std::unordered_map<uint32_t, size_t> image_index;
  std::unordered_map<uint64_t, size_t> point_index;
  std::vector<double> point_params(3 * (model->points3D.size() + num_mesh_hits));
  std::vector<double> pose_params(7 * num_images + 3 * stations.centers.size() + 8 * num_scans + 1);
  const auto rotation_of = [&](size_t image) { return &pose_params[7 * image]; };
  const auto translation_of = [&](size_t image) { return &pose_params[7 * image + 4]; };
  const auto center_of = [&](size_t station) { return &pose_params[7 * num_images + 3 * station]; };
  const size_t scans_begin = 7 * num_images + 3 * stations.centers.size();
  const auto scan_rotation = [&](size_t scan) { return &pose_params[scans_begin + 7 * scan]; };
  const auto scan_translation = [&](size_t scan) {
    return &pose_params[scans_begin + 7 * scan + 4];
  };
  double* const shared_scale = &pose_params[scans_begin + 7 * num_scans];
  const auto held_scale = [&](size_t scan) {
    return &pose_params[scans_begin + 7 * num_scans + 1 + scan];
  };
  for (const geom::Image& image : model->images) {
    const size_t i = image_index.emplace(image.image_id, image_index.size()).first->second;
    std::copy_n(image.cam_from_world.rotation.coeffs().data(), 4, rotation_of(i));
    std::copy_n(image.cam_from_world.translation.data(), 3, translation_of(i));
  }
  for (size_t k = 0; k < stations.centers.size(); ++k)
    std::copy_n(stations.centers[k].data(), 3, center_of(k));
  for (size_t i = 0; i < num_scans; ++i) {
    std::copy_n(scans[i].rotation.coeffs().data(), 4, scan_rotation(i));
    std::copy_n(scans[i].translation.data(), 3, scan_translation(i));
    *held_scale(i) = scans[i].scale;
  }
  *shared_scale = scans.empty() ? 1.0 : scans.front().scale;
  for (const geom::Point3D& point : model->points3D) {
    const size_t k = point_index.emplace(point.point3D_id, point_index.size()).first->second;
    std::copy_n(point.xyz.data(), 3, &point_params[3 * k]);
  }

  const auto add_reprojection = [&](const geom::Image& image, const geom::Camera& camera,
                                    const Eigen::Vector2d& xy, double sigma_px, double* point,
                                    ceres::LossFunction* loss) {
    const int station = station_of(image);
    const size_t i = image_index.at(image.image_id);
    if (station < 0) {
      return problem.AddResidualBlock(ReprojectionCost::Create(camera, xy, sigma_px), loss,
                                      rotation_of(i), translation_of(i), point);
    }
    return problem.AddResidualBlock(
        StationReprojectionCost::Create(camera, xy, sigma_px,
                                        stations.offset_of_image.at(image.image_id)),
        loss, rotation_of(i), center_of(station), point);
  };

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
    double* xyz = &point_params[3 * point_index.at(point.point3D_id)];
    for (const Observation& o : observations) {
      reprojection_blocks.push_back(add_reprojection(
          *o.image, *o.camera, o.xy, options.reprojection_sigma_px, xyz, reprojection_loss));
      ++observations_per_image[o.image->image_id];
    }
    if (!problem.HasParameterBlock(xyz)) problem.AddParameterBlock(xyz, 3);
    point_blocks.push_back(xyz);
  }
  summary.num_points = static_cast<int>(point_blocks.size());
  summary.num_observations = static_cast<int>(reprojection_blocks.size());

  // Scan parameters: the shared scale (or each held scan's own), rotation and translation.
  const auto scale_of = [&](int scan) {
    return options.refine_scans ? shared_scale : held_scale(scan);
  };

  // Space terms; mesh hits get a new point with their one observation (none for a plain BA, where
  // they would carry nothing).
  size_t next_mesh_point = model->points3D.size();
  for (const SpaceCorrespondence& c : correspondences) {
    std::vector<ceres::ResidualBlockId>& blocks =
        c.kind == SpaceTermKind::kGround ? ground_blocks : aerial_blocks;
    double* point = nullptr;
    if (c.point3D_id == geom::kInvalidPoint3DId) {
      if (omega_zero) continue;
      geom::Image* image = model->images.Find(c.image_id);
      const geom::Camera* camera = model->cameras.Find(image->camera_id);
      Require(camera != nullptr && camera->IsValid(),
              "image " + std::to_string(c.image_id) + " has no valid camera");
      // The new point starts on the captured pixel's ray, at the foot of the laser point: the
      // observation is met and the disagreement of laser and image counts as space error, which it
      // is. Started at the laser point it counted as reprojection error, which Eq. cost takes for
      // the SfM's own: on the small world omega came out 12 times larger (890, not 76), and the
      // SfM points near a scan ended 22.3 mm from their true places in it (median), not 20.1.
      const Eigen::Vector3d laser = scans[c.scan] * c.point_in_scan;
      const geom::Rigid3 world_from_cam = image->cam_from_world.Inverse();
      const Eigen::Vector3d ray = world_from_cam.rotation * camera->RayFromImg(c.xy_captured);
      const double along = ray.dot(laser - world_from_cam.translation);
      if ((image->cam_from_world * laser).z() <= 0.0 || !(along > 0.0)) {
        ++summary.num_skipped_observations;
        continue;
      }
      const Eigen::Vector3d initial = world_from_cam.translation + along * ray;
      point = &point_params[3 * next_mesh_point++];
      std::copy_n(initial.data(), 3, point);
      // The match's uncertainty is in this observation: a synthetic pixel spans footprint * f / z
      // captured pixels (about 3 for a ground image matched to its station's cube face). The
      // observation exists only by a synthetic-to-captured match, so it is part of the space term
      // and weighted by omega (the paper's omega balances the captured-to-captured matches against
      // the synthetic-to-captured ones). Weighted as the SfM's own, its stiffness and the space
      // term's would act in series: omega could never make the laser outweigh the images, and the
      // sweep flattened instead of rising again at large omega.
      const double match_px = options.space_sigma_match_px * c.footprint *
                              (0.5 * (camera->FocalX() + camera->FocalY())) /
                              (image->cam_from_world * laser).z();
      blocks.push_back(add_reprojection(*image, *camera, c.xy_captured,
                                        std::hypot(options.reprojection_sigma_px, match_px), point,
                                        space_loss));
      ++observations_per_image[image->image_id];
      point_blocks.push_back(point);
      ++summary.num_mesh_points;
    } else {
      point = &point_params[3 * point_index.at(c.point3D_id)];
    }
    // A track point's term carries the match's uncertainty too; a mesh hit's is in its observation.
    const double laser_sigma = options.space_sigma_base + options.space_sigma_per_metre * c.range;
    const double match_sigma =
        c.point3D_id == geom::kInvalidPoint3DId ? 0.0 : options.space_sigma_match_px * c.footprint;
    const double sigma = std::hypot(laser_sigma, match_sigma);
    blocks.push_back(problem.AddResidualBlock(SpaceCost::Create(c.point_in_scan, sigma), space_loss,
                                              scan_rotation(c.scan), scan_translation(c.scan),
                                              scale_of(c.scan), point));
    ++(c.kind == SpaceTermKind::kGround ? summary.num_ground : summary.num_aerial);
  }

  // Manifolds and what is held. A station's centre is held when its images together have too few
  // terms, and has one prior, as one camera centre.
  std::vector<int> observations_per_station(stations.centers.size(), 0);
  for (const auto& [image_id, count] : observations_per_image) {
    const auto it = stations.of_image.find(image_id);
    if (it != stations.of_image.end()) observations_per_station[it->second] += count;
  }
  for (size_t k = 0; k < stations.centers.size(); ++k) {
    double* center = center_of(k);
    if (!problem.HasParameterBlock(center)) continue;
    if (observations_per_station[k] < options.min_camera_observations) {
      problem.SetParameterBlockConstant(center);
    }
    if (options.camera_center_sigma > 0.0) {
      problem.AddResidualBlock(
          StationCenterPriorCost::Create(stations.centers[k], options.camera_center_sigma), nullptr,
          center);
    }
  }
  for (const geom::Image& image : model->images) {
    const size_t i = image_index.at(image.image_id);
    double* q = rotation_of(i);
    if (!problem.HasParameterBlock(q)) continue;
    Require(image.cam_from_world.rotation.coeffs().allFinite() &&
                image.cam_from_world.translation.allFinite(),
            "image " + std::to_string(image.image_id) + " has a non-finite pose");
    problem.SetManifold(q, new ceres::EigenQuaternionManifold);
    const bool in_station = station_of(image) >= 0;
    if (observations_per_image[image.image_id] < options.min_camera_observations) {
      problem.SetParameterBlockConstant(q);
      if (!in_station) problem.SetParameterBlockConstant(translation_of(i));
    }
    if (options.camera_center_sigma > 0.0 && !in_station) {
      problem.AddResidualBlock(
          CameraCenterPriorCost::Create(image.cam_from_world.Origin(), options.camera_center_sigma),
          nullptr, q, translation_of(i));
    }
    if (options.camera_rotation_sigma_deg > 0.0) {
      problem.AddResidualBlock(
          CameraRotationPriorCost::Create(image.cam_from_world.rotation,
                                          options.camera_rotation_sigma_deg * M_PI / 180.0),
          nullptr, q);
    }
    ++summary.num_images;
  }
  for (size_t i = 0; i < num_scans; ++i) {
    double* q = scan_rotation(i);
    if (!problem.HasParameterBlock(q)) continue;
    problem.SetManifold(q, new ceres::EigenQuaternionManifold);
    if (!scans_free) {
      problem.SetParameterBlockConstant(q);
      problem.SetParameterBlockConstant(scan_translation(i));
    }
  }
  for (size_t i = 0; i < num_scans; ++i) {
    if (problem.HasParameterBlock(held_scale(i))) problem.SetParameterBlockConstant(held_scale(i));
  }
  if (problem.HasParameterBlock(shared_scale)) {
    problem.SetParameterLowerBound(shared_scale, 0, 1e-12 * *shared_scale);
    if (!scans_free) problem.SetParameterBlockConstant(shared_scale);
  }

  // The gauge: unless held scans fix it, hold the best-observed camera and the scale coordinate of
  // the camera farthest from it.
  const bool scans_fix_gauge =
      !scans_free && !omega_zero && (!ground_blocks.empty() || !aerial_blocks.empty());
  if (!scans_fix_gauge) {
    const geom::Image* anchor = nullptr;
    int most = -1;
    for (const geom::Image& image : model->images) {
      auto it = observations_per_image.find(image.image_id);
      if (it != observations_per_image.end() && it->second > most) {
        most = it->second;
        anchor = &image;
      }
    }
    if (anchor != nullptr) {
      const int anchor_station = station_of(*anchor);
      const size_t a = image_index.at(anchor->image_id);
      problem.SetParameterBlockConstant(rotation_of(a));
      problem.SetParameterBlockConstant(anchor_station < 0 ? translation_of(a)
                                                           : center_of(anchor_station));
      const Eigen::Vector3d anchor_centre = anchor->cam_from_world.Origin();
      const geom::Image* second = nullptr;
      double farthest = 0.0;
      for (const geom::Image& image : model->images) {
        if (&image == anchor || observations_per_image.count(image.image_id) == 0) continue;
        if (anchor_station >= 0 && station_of(image) == anchor_station) continue;
        const double d = (image.cam_from_world.Origin() - anchor_centre).norm();
        if (d > farthest) {
          farthest = d;
          second = &image;
        }
      }
      if (second != nullptr) {
        // Scaling the SfM about the anchor's centre by c moves t_2 by (c - 1) R_2 (C_1 - C_2),
        // and a station's centre C_2 by (c - 1) (C_2 - C_1): hold the coordinate that moves most.
        const int second_station = station_of(*second);
        const Eigen::Vector3d moves =
            second_station < 0 ? Eigen::Vector3d(second->cam_from_world.rotation *
                                                 (anchor_centre - second->cam_from_world.Origin()))
                               : Eigen::Vector3d(second->cam_from_world.Origin() - anchor_centre);
        int axis = 0;
        moves.cwiseAbs().maxCoeff(&axis);
        problem.SetManifold(second_station < 0 ? translation_of(image_index.at(second->image_id))
                                               : center_of(second_station),
                            new ceres::SubsetManifold(3, {axis}));
      } else if (problem.HasParameterBlock(shared_scale)) {
        problem.SetParameterBlockConstant(shared_scale);  // one camera cannot fix the scale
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

  // Back into the model and the scans; an image of a station takes the station's centre as solved
  // plus its own offset.
  for (geom::Image& image : model->images) {
    const size_t i = image_index.at(image.image_id);
    image.cam_from_world.rotation =
        Eigen::Map<const Eigen::Quaterniond>(rotation_of(i)).normalized();
    const int station = station_of(image);
    image.cam_from_world.translation =
        station < 0 ? Eigen::Vector3d(Eigen::Map<const Eigen::Vector3d>(translation_of(i)))
                    : Eigen::Vector3d(-(image.cam_from_world.rotation *
                                        (Eigen::Map<const Eigen::Vector3d>(center_of(station)) +
                                         stations.offset_of_image.at(image.image_id))));
  }
  for (geom::Point3D& point : model->points3D) {
    point.xyz =
        Eigen::Map<const Eigen::Vector3d>(&point_params[3 * point_index.at(point.point3D_id)]);
  }
  for (size_t i = 0; i < num_scans; ++i) {
    scans[i].rotation = Eigen::Map<const Eigen::Quaterniond>(scan_rotation(i)).normalized();
    scans[i].translation = Eigen::Map<const Eigen::Vector3d>(scan_translation(i));
    scans[i].scale = options.refine_scans ? *shared_scale : *held_scale(i);
  }
  summary.scale = scans.empty() ? *shared_scale : scans.front().scale;
  summary.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return summary;
}

}  // namespace scanmerge::optimize
