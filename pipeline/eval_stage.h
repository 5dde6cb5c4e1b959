// `scanmerge eval`: the paper's evaluation (Sec. IV) against truth/ (written by `scanmerge sim`):
//
// - Merging RMS, the paper's Quantitative Measure: for each reference pair (an SfM point and the
//   true surface point it belongs to), the distance in metres between the merged SfM point mapped
//   into the nearest scan's frame (sfm_from_scan^-1, the scan frame is metric) and that scan's view
//   of the true point (scan_from_world * world). For the coarse registration (coarse/), the fine
//   merge (merged/) and both baselines (Table comparison).
// - The ω sweep (Table omega): lg(r_c) = -3..3 with r_c = C_S(ω) / C_R, one ComputeMerge each.
// - Completeness (Table reconstruction): precision, recall and F-score at τ
// (pipeline/completeness.h)
//   of the image-only result (the SfM points without the aerial ones) and of ours (those plus the
//   laser points), with the scans planned at t_c = 1/16, 1/8, 1/4 where they are in the workspace.
//   Both are brought into the world frame by the best similarity of their camera centres to the
//   true ones, as Tanks and Temples aligns a reconstruction by its trajectory. The ground truth is
//   the true mesh sampled at truth/world.json's gt_spacing, streamed (geom::SurfaceSampler), never
//   stored; by default only the part a laser scanner sees from some ground station, as the paper's
//   ground truth is laser scans (and it drops the aerial SfM points for want of airborne ones).
// - Pose errors of cameras (after that similarity) and of scans against truth.
//
// Outputs (eval/, through RunStage): report.json (keys in docs/eval_report.md), report.md (the
// tables in the paper's layout), precision.png and recall.png (curves over τ), precision_fine.ply
// and recall_fine.ply (Tanks-and-Temples-style error colours; one voxel per 5 cm cube).
#pragma once

#include <array>
#include <cstdint>
#include <filesystem>
#include <map>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include <Eigen/Core>
#include <nlohmann/json.hpp>

#include "geom/point_cloud.h"
#include "geom/reconstruction.h"
#include "geom/rigid3.h"
#include "geom/surface_sampler.h"
#include "pipeline/completeness.h"
#include "pipeline/merge_stage.h"
#include "pipeline/stage.h"
#include "pipeline/surface_visibility.h"
#include "pipeline/workspace.h"
#include "render/image.h"

namespace scanmerge::pipeline {

// ---------------------------------------------------------------------------------------------
// Truth.

struct ReferencePair {
  uint64_t point3D_id = 0;
  Eigen::Vector3d world = Eigen::Vector3d::Zero();  // the true surface point
  bool indoor = false;
};

struct TrueCamera {
  geom::Rigid3 cam_from_world;
  bool aerial = false;
  bool indoor = false;
};

struct EvalTruth {
  std::vector<ReferencePair> reference_pairs;           // truth/reference_pairs.json
  std::map<std::string, geom::Rigid3> world_from_scan;  // truth/scans.json (may be empty)
  std::map<std::string, TrueCamera> cameras;            // truth/cameras.json, by image name
  std::optional<double> sfm_scale;  // truth/sfm_error.json: SfM units per metre, without drift
  // truth/world.json: how the dense ground truth is drawn from truth/mesh.ply (gt_spacing,
  // gt_seed, gt_patch_size); absent without world.json.
  std::optional<geom::SurfaceSamplerOptions> gt_sampling;
  std::optional<double> reference_radius;  // truth/world.json, when given
  std::filesystem::path mesh;              // truth/mesh.ply and truth/faces.csv (indoor labels);
  std::filesystem::path faces;             //   empty when either is absent
  // truth/points.csv, when present: the true surface point of every consistent SfM point on a face.
  std::map<uint64_t, Eigen::Vector3d> sfm_point_world;
};

// Reads truth/. Throws scanmerge::Error naming the file and key when truth/ or
// reference_pairs.json or cameras.json is missing, or any file is malformed.
EvalTruth LoadEvalTruth(const Workspace& workspace);

// ---------------------------------------------------------------------------------------------
// Merging accuracy (the paper's Quantitative Measure).

using ScanPoses = std::vector<std::pair<std::string, geom::Sim3>>;  // name, sfm_from_scan

struct PairError {
  uint64_t point3D_id = 0;
  bool indoor = false;
  std::string scan;    // the scan it was measured in: the nearest (true origin) of those given
  double error = 0.0;  // metres, in that scan's frame
};

struct MergingAccuracy {
  double rms = 0.0;  // metres; 0 when no pair was measured
  double rms_indoor = 0.0;
  double rms_outdoor = 0.0;
  int num_indoor = 0;
  int num_outdoor = 0;
  int num_missing = 0;  // reference points the model lacks
  int num_unseen = 0;   // reference points no given scan saw (no laser point to compare with)
  std::vector<PairError> pairs;
};

// A ratio of two methods' errors over the samples both measured (matched by point3D_id), with its
// 95 % paired bootstrap interval: the common samples' clusters resampled with replacement
// `resamples` times (a fixed generator, so the interval is the same on every run), the ratio taken
// each time, and the 2.5th and 97.5th percentiles kept. The interval says which rankings the
// samples can tell apart.
struct ErrorRatio {
  double ratio = 0.0;  // over the common samples
  double low = 0.0, high = 0.0;
  int num_samples = 0;   // common samples
  int num_clusters = 0;  // the units resampled
};

// RMS(a) / RMS(b) over the reference pairs, each pair its own cluster. Twenty pairs, a few of them
// imprecise SfM points, make a ratio's spread wide. nullopt with fewer than 2 common pairs or when
// b's errors are all 0; scanmerge::Error for resamples < 1.
std::optional<ErrorRatio> BootstrapRmsRatio(const std::vector<PairError>& a,
                                            const std::vector<PairError>& b, int resamples = 2000);

// Which scans saw each reference point: per scan, one flag per truth.reference_pairs entry, set
// when one of the scan's laser points (points_in_scan, its own frame) lies within `radius` metres
// of the true point seen from the scan's true pose. A pair has a laser point only there, as the
// paper picks its pairs on both clouds. Throws scanmerge::Error for a scan truth/scans.json lacks.
using PairVisibility = std::map<std::string, std::vector<uint8_t>>;
PairVisibility ComputePairVisibility(
    const EvalTruth& truth,
    const std::map<std::string, std::vector<Eigen::Vector3f>>& points_in_scan, double radius);

// The pairs to measure: truth/reference_pairs.json lists candidates in farthest-point order, and
// the paper's surveyor picks pairs on both clouds, evenly spread; so the first `pairs` / 2 outdoor
// and indoor candidates that some scan saw are kept (evenly spread over what the scans cover).
// Restricts the truth's pairs and every scan's flags to them, in candidate order.
void SelectReferencePairs(int pairs, EvalTruth* truth, PairVisibility* visibility);

// Each pair is measured in the nearest (by true origin) of the given scans that saw it (every scan
// when `visibility` is null); a pair no given scan saw counts in num_unseen. Throws
// scanmerge::Error when `sfm_from_scan` is empty or names a scan truth/scans.json lacks.
MergingAccuracy ComputeMergingAccuracy(const geom::Reconstruction& model,
                                       const ScanPoses& sfm_from_scan, const EvalTruth& truth,
                                       const PairVisibility* visibility = nullptr);

// Every SfM point near a scan, measured as a reference pair is: a check of each scan's whole
// neighbourhood (thousands of points, of every precision) where the paper's measure takes 40
// picked ones. A point counts when it is in the model, truth.sfm_point_world has its true surface
// point, and the nearest given scan's true origin lies within `radius` metres of it; it is
// measured in that scan.
struct NearScanError {
  uint64_t point3D_id = 0;
  Eigen::Vector3d world = Eigen::Vector3d::Zero();  // its true place
  double error = 0.0;                               // metres, in its scan's frame
};

struct NearScanAccuracy {
  int num_points = 0;
  double median = 0.0;  // metres; 0 when no point was measured
  double p90 = 0.0;     // the 90th percentile
  std::vector<NearScanError> points;
};

// Throws scanmerge::Error when `sfm_from_scan` names a scan truth/scans.json lacks.
NearScanAccuracy ComputeNearScanAccuracy(const geom::Reconstruction& model,
                                         const ScanPoses& sfm_from_scan, const EvalTruth& truth,
                                         double radius);

// median(a) / median(b) over the points both measured, with its interval from a cluster
// bootstrap: the points are grouped by the cube of edge `cell` metres their true places fall in,
// and cubes, not points, are resampled, since the points of one cube share the cameras that placed
// them and so their errors (a bootstrap over points took 17 616 points near the small world's
// scans for as many independent ones). nullopt with fewer than 2 cubes or when b's median is 0;
// scanmerge::Error for resamples < 1 or cell <= 0.
std::optional<ErrorRatio> BootstrapMedianRatio(const NearScanAccuracy& a, const NearScanAccuracy& b,
                                               double cell, int resamples = 2000);

// ---------------------------------------------------------------------------------------------
// Pose errors.

struct ScanPoseError {
  std::string name;
  double position = 0.0;      // metres
  double rotation_deg = 0.0;  // degrees
  double scale = 1.0;         // of the estimated world_from_scan; 1 is right
};

struct PoseErrors {
  // The best similarity of the model's camera centres onto the true ones (Umeyama).
  geom::Sim3 world_from_sfm;
  int num_cameras = 0;
  double position_rms = 0.0;  // metres, camera centres after world_from_sfm
  double position_median = 0.0;
  double position_max = 0.0;
  double rotation_mean_deg = 0.0;
  double rotation_median_deg = 0.0;
  double rotation_max_deg = 0.0;
  std::vector<ScanPoseError> scans;  // world_from_sfm * sfm_from_scan against the truth
};

// Cameras are matched by image name. Throws scanmerge::Error (naming truth/cameras.json) when fewer
// than 3 cameras match or their centres do not fix a similarity.
PoseErrors ComputePoseErrors(const geom::Reconstruction& model, const ScanPoses& sfm_from_scan,
                             const EvalTruth& truth);

// ---------------------------------------------------------------------------------------------
// Completeness.

// The SfM points without the aerial ones (the paper removes them: there is no airborne laser
// data): points none of whose observations is from a ground image, by the truth's aerial flags.
std::vector<Eigen::Vector3f> GroundSfmPoints(const geom::Reconstruction& model,
                                             const EvalTruth& truth,
                                             const geom::Sim3& world_from_sfm);

// One flag per face of a mesh of `num_faces` faces: its indoor label in truth/faces.csv. Throws
// scanmerge::Error for a malformed file or one that misses a face or names one beyond num_faces.
std::vector<uint8_t> ReadFaceIndoor(const std::filesystem::path& faces_path, size_t num_faces);

// ---------------------------------------------------------------------------------------------
// Plots.

struct PlotSeries {
  std::string label;
  geom::Rgb8 color = {0, 0, 0};
  std::vector<Eigen::Vector2d> points;  // (x, y) in data units
};

struct LinePlot {
  std::string title;
  std::string x_label;
  std::string y_label;
  double x_min = 0.0, x_max = 1.0, y_min = 0.0, y_max = 1.0;
  int width = 640, height = 420;
  std::vector<PlotSeries> series;
};

// A white canvas with the axes, ticks and their values, the title and axis labels, one polyline per
// series and a legend with each series' colour. Text uses a built-in 5x7 font (upper case, digits,
// a few signs; lower case is drawn as upper case). Throws scanmerge::Error for an empty range or a
// canvas under 200 x 150.
render::Image<geom::Rgb8> DrawLinePlot(const LinePlot& plot);

// ---------------------------------------------------------------------------------------------
// The stage.

// The t_c of Table reconstruction's columns.
inline constexpr std::array<double, 3> kReconstructionTableTcs = {1.0 / 16, 1.0 / 8, 1.0 / 4};

struct EvalOptions {
  // Completeness threshold in metres; 0: the paper's 1 cm where the ground truth is dense enough
  // for its voxels (τ/2 >= 2 x gt_spacing, so no voxel of the surface is left empty), else 4 x
  // gt_spacing; 5 cm without a ground truth.
  double tau = 0.0;
  // A scan saw a reference point when a laser point lies this close to it (metres); 0: truth/
  // world.json's reference_radius (about twice the scanner's point spacing), 10 cm without one.
  double reference_radius = 0.0;
  // Reference pairs measured, half outdoor, half indoor (the paper: 40); SelectReferencePairs.
  int reference_pairs = 40;
  // ComputeNearScanAccuracy's radius (metres): the SfM points this close to a scan are measured.
  double near_scan_radius = 10.0;
  // BootstrapMedianRatio's cube edge (metres) for the near-scan intervals.
  double near_scan_cell = 5.0;
  int curve_points = 40;     // thresholds over (0, 4 τ] for the curves
  bool baselines = true;     // the two ICP baselines (ComputeBaseline)
  bool omega_sweep = true;   // Table omega
  bool completeness = true;  // Table reconstruction (the longest part: the dense ground truth)
  // The completeness ground truth: true, the part of the true surface that a laser scanner with
  // gt_scanner's reach sees from some ground station (truth/cameras.json's stations), judged in
  // pieces of gt_piece_size metres (pipeline/surface_visibility.h); false, the whole surface.
  bool gt_scanned_only = true;
  double gt_piece_size = 0.25;
  ScannerReach gt_scanner;
  std::vector<int> omega_lg = {-3, -2, -1, 0, 1, 2, 3};  // lg(r_c)
  MergeOptions merge;                                    // for the sweep and the baselines
  int threads = 0;  // 0: the process default (render::ResolveThreads); results do not depend on it
  void Check() const;
  nlohmann::json ToJson() const;
};

struct EvalSummary {
  nlohmann::json report;  // eval/report.json
  std::string markdown;   // eval/report.md
  std::string tables;     // what the stage prints: the tables in plain text
};

// Computes everything and writes eval/ (RunStage). Reads merged/ for the fine result, coarse/ for
// the coarse one, and LoadMergeInputs for the sweep and the baselines when they are on. Throws
// scanmerge::Error naming the file for missing or malformed inputs.
StageOutcome RunEvalStage(const Workspace& workspace, const EvalOptions& options, bool force,
                          EvalSummary* summary = nullptr);

}  // namespace scanmerge::pipeline
