// The generalized bundle adjustment of the paper's fine merging (Sec. III-C, Eq. ErEs): camera
// poses R_j, t_j (intrinsics fixed), SfM points X_k, one scale s shared by all scans and a rotation
// R_i and translation t_i per scan, refined together by minimising
//
//   sum_jk rho(E_R(j, k)) + omega * sum_i (sum_m rho(E_S^G(i, m)) + sum_n rho(E_S^A(i, n)))
//
// with rho the Huber loss, E_R the squared reprojection error in units of its sigma (pixels) and
// E_S the squared space error of a laser point against its SfM point in units of the laser point's
// sigma = a + b * range (metres). omega comes from Eq. cost (the initial weighted space cost equals
// the initial reprojection cost, or a given ratio of it) or is given.
//
// Scale and gauge. sfm_from_scan_i = {s, R_i, t_i}: x_sfm = s R_i x_scan + t_i. The space residual
// is measured in the scan's frame, in metres: r = R_i^T (X_k - t_i) / s - x_scan. Measured in the
// SfM frame instead (s R_i x_scan + t_i - X_k) it would shrink with the whole SfM and s together,
// so the optimiser could lower it for free down to a collapse; in the scan frame it is invariant
// under any similarity of the SfM frame applied to the cameras, the points and the scans (the
// reprojection errors are too), which leaves that similarity, 7 degrees of freedom, as the gauge.
// It is fixed explicitly: when the scans are refined, the camera with the most observations is held
// and one translation coordinate of the camera farthest from it (the one that moves most with the
// SfM's scale), as COLMAP does, so the result stays in the input SfM's frame and s measures the
// SfM's scale against the laser; when the scans are held constant they fix the gauge themselves.
//
// Stations. The ground images of a station are taken from one tripod (a panoramic head turning
// about one centre), so images whose input centres lie within station_center_tolerance of each
// other share one centre parameter, each keeping its own rotation and its input offset from the
// station's mean centre, as a photogrammetry package's camera stations do. Moved independently,
// the 45 centres of a station spread by 15 mm (median) on the small world, a false baseline the
// points then use; shared, the fine cameras' RMS against truth is 15.1 mm instead of 20.1 (input
// 13.6) and the reference-pair RMS 279 mm instead of 282.
//
// Correspondences whose SfM side is a mesh hit (no SfM point) get a new point with the single
// observation of the captured image plus the space term: the match says that this pixel of image j
// sees that laser point, which constrains camera j against the scan (2 + 3 equations for 3
// unknowns). The observation's sigma includes the match's (see space_sigma_match_px), and it
// counts as part of the space term (weighted by omega, summed in its kind's cost): it comes from a
// synthetic-to-captured match, the side of the balance omega weights. Holding the
// mesh hit fixed instead would tie the scan to the mesh, which is built from the very SfM points
// being corrected. The new point starts on the captured pixel's ray at the foot of the laser point
// under the scan's initial similarity, not at the mesh hit: where the SfM is sparse the mesh is
// metres off, and a start there drags the scan after it. The new points are not written into the
// model.
#pragma once

#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "geom/reconstruction.h"
#include "geom/rigid3.h"

namespace scanmerge::optimize {

enum class SpaceTermKind { kGround, kAerial };

// A laser point and the SfM point seen at the same image feature (E_S^G or E_S^A).
struct SpaceCorrespondence {
  SpaceTermKind kind = SpaceTermKind::kGround;
  int scan = 0;  // index into the scans passed to the solver
  // The SfM point; geom::kInvalidPoint3DId for a mesh hit, which then needs the observation below.
  uint64_t point3D_id = geom::kInvalidPoint3DId;
  uint32_t image_id = 0;                                    // mesh hit: the captured image
  Eigen::Vector2d xy_captured = Eigen::Vector2d::Zero();    // mesh hit: its pixel
  Eigen::Vector3d point_in_sfm = Eigen::Vector3d::Zero();   // mesh hit (reported, not used)
  Eigen::Vector3d point_in_scan = Eigen::Vector3d::Zero();  // the laser point
  double range = 0.0;  // metres from the scan origin, for the laser point's sigma
  // Metres a pixel of the synthetic view spans at the laser point: the match's own uncertainty.
  double footprint = 0.0;
};

enum class LinearSolver { kAuto, kDenseSchur, kSparseSchur, kIterativeSchur };
const char* ToString(LinearSolver solver);

struct GeneralizedBaOptions {
  // omega >= 0 is used as given; omega < 0 sets it by Eq. cost, scaled by cost_ratio:
  // omega = cost_ratio * C_R / S, so that the initial weighted space cost C_S(omega) is cost_ratio
  // times the initial reprojection cost C_R (the paper: cost_ratio = 1; its Table omega sweeps
  // lg(cost_ratio) = -3..3). omega = 0 is a plain BA: the scans and scale are held and the mesh
  // hits left out (the space costs are still reported).
  double omega = -1.0;
  double cost_ratio = 1.0;
  // Huber's delta on the normalised residual norm sqrt(E) of both terms (sigma units).
  double huber_delta = 2.0;
  // Sigma of an image observation in pixels (COLMAP models carry no feature scale).
  double reprojection_sigma_px = 1.0;
  // Sigma of a laser correspondence: the laser point's own noise a + b * range (metres) and that
  // of the match, m pixels of the synthetic view where it was made. A track point's space term
  // takes both, sqrt((a + b * range)^2 + (m * footprint)^2); a mesh hit's space term takes the
  // laser's alone and its observation the match's, sqrt(sigma_px^2 + (m * footprint * f / z)^2)
  // pixels, since that is where a match errs: in the image, not along the ray. The match
  // dominates: a pixel of a 384-pixel cube face spans 5 cm at 10 m (3 pixels of a ground image),
  // one of an aerial view 10 cm or more, where the laser's a + b * range is 2 cm.
  double space_sigma_base = 0.01;
  double space_sigma_per_metre = 0.001;
  double space_sigma_match_px = 1.0;
  // Sigma (SfM units) of a prior holding each camera centre near where the SfM put it; 0 turns it
  // off. Images of one station share a centre, so a camera whose points are all seen only from its
  // own station has a translation no reprojection constrains: without the prior such cameras
  // wander metres away (seen on the tiny world), and at 0.5 the small world's ground cameras with
  // 15-50 observations still moved 0.5 m (camera RMS against truth 13.6 mm in, 70.7 mm out); at
  // 0.05, the size of an SfM's drift, 23.9 mm. Well-observed cameras move freely within it.
  double camera_center_sigma = 0.05;
  // Sigma (degrees) of the same prior on each camera's rotation; 0 turns it off. The images of a
  // few neighbouring stations that share points only among themselves form a block that can turn
  // about its centres with its points (the small world: 5 deg, a well-triangulated point moved
  // 0.87 m with sub-pixel residuals). An SfM's rotations are good to a few hundredths of a degree.
  double camera_rotation_sigma_deg = 0.2;
  // Images whose centres lie within this distance (SfM units; chained, as one station) share one
  // centre parameter; 0 gives every image its own.
  double station_center_tolerance = 0.01;
  // A camera with fewer reprojection terms than this keeps its pose: a handful of observations,
  // some of them wrong matches, can turn it by degrees (COLMAP registers no image on so few).
  int min_camera_observations = 15;
  // False holds every scan's sfm_from_scan (each with its own scale) constant: the scans then fix
  // the gauge and only cameras and points move (the camera refinement of Schöps et al.).
  bool refine_scans = true;

  int max_num_iterations = 100;
  double function_tolerance = 1e-6;
  double gradient_tolerance = 1e-10;
  double parameter_tolerance = 1e-8;
  // Chosen by the number of refined cameras as COLMAP does (kAuto): dense Schur up to
  // max_images_dense_schur, sparse Schur up to max_images_sparse_schur (when Ceres has a sparse
  // library), iterative Schur beyond.
  LinearSolver linear_solver = LinearSolver::kAuto;
  int max_images_dense_schur = 50;
  int max_images_sparse_schur = 1000;
  // 1 keeps the result bit-identical from run to run (the Schur complement sums in a fixed order).
  int num_threads = 1;
  // A progress line per iteration on stderr (geom/progress.h); off for callers that solve many
  // times, as the eval's omega sweep does.
  bool show_progress = false;

  // Throws std::invalid_argument for a non-finite value, cost_ratio <= 0, huber_delta <= 0, a sigma
  // <= 0 (base) or < 0 (per metre), station_center_tolerance < 0, max_num_iterations < 0,
  // tolerances < 0, num_threads < 1 or image limits < 0.
  void Check() const;
};

// The linear solver kAuto picks for `num_images` refined cameras; an explicit choice is returned
// as it is, except sparse Schur without a sparse library in Ceres, which becomes iterative.
LinearSolver ChooseLinearSolver(const GeneralizedBaOptions& options, int num_images);

// Sums of rho(E) over each term, unweighted (omega not applied): the paper's sums in Eq. cost.
struct GbaTermCosts {
  double reprojection = 0.0;  // C_R
  double ground = 0.0;        // sum_m rho(E_S^G), a mesh hit's observation included
  double aerial = 0.0;        // sum_n rho(E_S^A), likewise
  double space() const { return ground + aerial; }
};

struct GeneralizedBaSummary {
  double omega = 0.0;
  // C_S(omega) / C_R at the start (1 for omega by Eq. cost with cost_ratio 1).
  double initial_cost_ratio = 0.0;
  GbaTermCosts initial;
  GbaTermCosts final;
  int num_images = 0;                // refined cameras (the gauge camera included)
  int num_stations = 0;              // groups of two or more images sharing one centre
  int num_points = 0;                // refined SfM points
  int num_observations = 0;          // reprojection terms
  int num_ground = 0;                // E_S^G terms
  int num_aerial = 0;                // E_S^A terms
  int num_mesh_points = 0;           // new points for mesh-hit correspondences
  int num_skipped_observations = 0;  // behind the camera at the start, or of points seen once
  std::string linear_solver;
  int num_iterations = 0;
  double seconds = 0.0;                // the whole solve
  double seconds_per_iteration = 0.0;  // Ceres' minimizer time / iterations
  bool converged = false;              // Ceres stopped by a tolerance
  std::string termination;             // Ceres' message
  // The shared scale s after the solve (the first scan's when the scans were held).
  double scale = 1.0;

  std::string BriefReport() const;
};

// x_scan error of a laser point against an SfM point, in metres in the scan frame:
// R^T (point_in_sfm - t) / s - point_in_scan. Invariant under a similarity of the SfM frame.
Eigen::Vector3d SpaceResidual(const geom::Sim3& sfm_from_scan, const Eigen::Vector3d& point_in_sfm,
                              const Eigen::Vector3d& point_in_scan);

// Refines `model` (camera poses and the points observed at least twice or tied to a laser point)
// and `sfm_from_scan` (one per scan; with refine_scans they must share one scale) in place. Throws
// std::invalid_argument when the options fail Check(), a correspondence names a scan, point or
// image that does not exist, a mesh hit has no observation, the scans' scales differ under
// refine_scans, or anything is non-finite. Only parameters with a term move; the rest stay.
GeneralizedBaSummary RunGeneralizedBundleAdjustment(
    const GeneralizedBaOptions& options, std::span<const SpaceCorrespondence> correspondences,
    geom::Reconstruction* model, std::vector<geom::Sim3>* sfm_from_scan);

}  // namespace scanmerge::optimize
