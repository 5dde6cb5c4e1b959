#include "pipeline/merge_stage.h"

#include <algorithm>
#include <cmath>
#include <map>
#include <set>
#include <stdexcept>

#include "geom/colmap_io.h"
#include "geom/error.h"
#include "geom/kdtree.h"
#include "pipeline/completeness.h"
#include "pipeline/json_io.h"
#include "pipeline/scan_set.h"

namespace scanmerge::pipeline {
namespace {

namespace fs = std::filesystem;

std::string CorrespondenceKey(size_t index, const char* member) {
  return "correspondences[" + std::to_string(index) + "]." + member;
}

// The inlier correspondences of one registered scan, as solver terms for scan `scan_index`.
// A track point counts as the laser point's SfM side only within max_track_distance of it under
// the start pose `sfm_from_scan` (MergeOptions; 0: never).
std::vector<optimize::SpaceCorrespondence> InlierTerms(const MergeInputs::Scan& scan,
                                                       const geom::Sim3& sfm_from_scan,
                                                       int scan_index,
                                                       const geom::Reconstruction& model,
                                                       double max_track_distance) {
  std::vector<optimize::SpaceCorrespondence> terms;
  auto add = [&](const std::vector<int>& indices, optimize::SpaceTermKind kind) {
    for (int index : indices) {
      const Correspondence& c = scan.matches.correspondences[index];
      optimize::SpaceCorrespondence term;
      term.kind = kind;
      term.scan = scan_index;
      term.point3D_id = geom::kInvalidPoint3DId;
      if (c.source == SfmPointSource::kTrack && max_track_distance > 0.0) {
        const geom::Point3D* point = model.points3D.Find(static_cast<uint64_t>(c.point3D_id));
        if (point != nullptr &&
            (sfm_from_scan * c.point_in_scan - point->xyz).norm() <= max_track_distance) {
          term.point3D_id = point->point3D_id;
        }
      }
      term.image_id = static_cast<uint32_t>(c.image_id);
      term.xy_captured = c.xy_captured;
      term.point_in_sfm = c.point_in_sfm;
      term.point_in_scan = c.point_in_scan;
      term.range = c.range;
      term.footprint = c.footprint;
      terms.push_back(term);
    }
  };
  add(scan.coarse.inliers_ground, optimize::SpaceTermKind::kGround);
  add(scan.coarse.inliers_aerial, optimize::SpaceTermKind::kAerial);
  return terms;
}

double LaserReprojectionRms(const std::vector<optimize::SpaceCorrespondence>& terms,
                            const geom::Reconstruction& model, const geom::Sim3& sfm_from_scan) {
  double sum = 0.0;
  int n = 0;
  for (const optimize::SpaceCorrespondence& term : terms) {
    const geom::Image& image = *model.images.Find(term.image_id);
    const Eigen::Vector3d in_cam = image.cam_from_world * (sfm_from_scan * term.point_in_scan);
    if (!(in_cam.z() > 0.0)) continue;
    sum +=
        (model.cameras.Find(image.camera_id)->ImgFromCam(in_cam) - term.xy_captured).squaredNorm();
    ++n;
  }
  return n == 0 ? 0.0 : std::sqrt(sum / n);
}

// The registered scans with at least one inlier, their start poses (MergeOptions::start), the poses
// Eq. cost is taken at (MergeOptions::omega_from) and terms, and the left-out ones.
struct Registered {
  std::vector<const MergeInputs::Scan*> scans;
  std::vector<geom::Sim3> start;
  std::vector<geom::Sim3> omega_from;
  std::vector<std::vector<optimize::SpaceCorrespondence>> terms;  // per scan, scan index = position
  std::vector<LeftOutScan> left_out;
  std::vector<std::string> without_ransac;
};

Registered SelectRegistered(const MergeInputs& inputs, const MergeOptions& options) {
  Registered r;
  for (const MergeInputs::Scan& scan : inputs.scans) {
    if (scan.coarse.status != CoarseStatus::kRegistered) {
      r.left_out.push_back({scan.name, scan.coarse.reason});
      continue;
    }
    const geom::Sim3& start = PoseOf(scan.coarse, options.start);
    std::vector<optimize::SpaceCorrespondence> terms = InlierTerms(
        scan, start, static_cast<int>(r.scans.size()), inputs.model, options.max_track_distance);
    if (terms.empty()) {
      r.left_out.push_back({scan.name, "registered without inlier correspondences"});
      continue;
    }
    const bool wants_ransac =
        options.start == CoarsePose::kRansac || options.omega_from == CoarsePose::kRansac;
    if (wants_ransac && RansacModel(scan.coarse) == nullptr) r.without_ransac.push_back(scan.name);
    r.scans.push_back(&scan);
    r.start.push_back(start);
    r.omega_from.push_back(PoseOf(scan.coarse, options.omega_from));
    r.terms.push_back(std::move(terms));
  }
  if (r.scans.empty()) {
    throw Error((inputs.workspace / "coarse").string(), "",
                "no registered scan with inliers to merge");
  }
  return r;
}

// Inlier-weighted geometric mean of the scales of `poses` (one per registered scan).
double MeanScale(const Registered& r, const std::vector<geom::Sim3>& poses) {
  double log_sum = 0.0, weight = 0.0;
  for (size_t i = 0; i < r.scans.size(); ++i) {
    const double n = static_cast<double>(r.terms[i].size());
    log_sum += n * std::log(poses[i].scale);
    weight += n;
  }
  return std::exp(log_sum / weight);
}

// The coarse similarity under the shared scale, rescaled about the centroid of the scan's inlier
// laser points so that the scan's matched part stays where registration put it. (Refitting the
// rigid part to the inliers' SfM sides instead would undo the registration's refinement: most of
// them are mesh hits, metres off where the SfM is sparse.)
geom::Sim3 RescaledAboutInliers(const std::vector<optimize::SpaceCorrespondence>& terms,
                                const geom::Sim3& coarse, double scale) {
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
  for (const optimize::SpaceCorrespondence& term : terms) centroid += term.point_in_scan;
  if (!terms.empty()) centroid /= static_cast<double>(terms.size());
  return geom::Sim3(scale, coarse.rotation,
                    coarse.translation + (coarse.scale - scale) * (coarse.rotation * centroid));
}

// `poses` under their inlier-weighted mean scale when the scans are refined, as they are otherwise.
std::vector<geom::Sim3> StartPoses(const Registered& r, const std::vector<geom::Sim3>& poses,
                                   const MergeOptions& options) {
  if (!options.solver.refine_scans) return poses;
  const double scale = MeanScale(r, poses);
  std::vector<geom::Sim3> rescaled;
  for (size_t i = 0; i < poses.size(); ++i) {
    rescaled.push_back(RescaledAboutInliers(r.terms[i], poses[i], scale));
  }
  return rescaled;
}

std::vector<MergedScan> Scans(const Registered& r, const geom::Reconstruction& before,
                              const geom::Reconstruction& after,
                              const std::vector<geom::Sim3>& sfm_from_scan) {
  std::vector<MergedScan> scans;
  for (size_t i = 0; i < r.scans.size(); ++i) {
    MergedScan s;
    s.name = r.scans[i]->name;
    s.sfm_from_scan = sfm_from_scan[i];
    for (const optimize::SpaceCorrespondence& term : r.terms[i]) {
      ++(term.kind == optimize::SpaceTermKind::kGround ? s.ground : s.aerial);
    }
    s.laser_rms_px_before = LaserReprojectionRms(r.terms[i], before, r.start[i]);
    s.laser_rms_px_after = LaserReprojectionRms(r.terms[i], after, sfm_from_scan[i]);
    scans.push_back(s);
  }
  return scans;
}

void FinishResult(MergeResult* result, double scale) {
  result->scale = scale;
  result->metric_from_sfm =
      geom::Sim3(1.0 / scale, Eigen::Quaterniond::Identity(), Eigen::Vector3d::Zero());
}

std::vector<Eigen::Vector3d> ModelPoints(const geom::Reconstruction& model) {
  std::vector<Eigen::Vector3d> points;
  points.reserve(model.points3D.size());
  for (const geom::Point3D& p : model.points3D) points.push_back(p.xyz);
  return points;
}

geom::Scan LoadPoints(const MergeInputs::Scan& scan) {
  ScanEntry entry;
  entry.name = scan.name;
  entry.points_path = scan.points_path;
  return LoadScan(entry);
}

std::vector<optimize::SpaceCorrespondence> Flatten(const Registered& r) {
  std::vector<optimize::SpaceCorrespondence> all;
  for (const auto& terms : r.terms) all.insert(all.end(), terms.begin(), terms.end());
  return all;
}

optimize::GeneralizedBaSummary Solve(const optimize::GeneralizedBaOptions& options,
                                     const std::vector<optimize::SpaceCorrespondence>& terms,
                                     geom::Reconstruction* model,
                                     std::vector<geom::Sim3>* sfm_from_scan,
                                     const fs::path& workspace) {
  try {
    return optimize::RunGeneralizedBundleAdjustment(options, terms, model, sfm_from_scan);
  } catch (const std::exception& e) {
    // The inputs were checked on load; what remains is a model the solver cannot use.
    throw Error(workspace.string(), "merge", e.what());
  }
}

nlohmann::json CostsToJson(const optimize::GbaTermCosts& costs, double omega) {
  return {{"reprojection", costs.reprojection},
          {"ground", costs.ground},
          {"aerial", costs.aerial},
          {"space_weighted", omega * costs.space()}};
}

}  // namespace

void MergeOptions::Check() const {
  try {
    solver.Check();
    icp.Check();
  } catch (const std::invalid_argument& e) {
    throw Error("", "merge options", e.what());
  }
  if (normal_neighbors < 3) throw Error("", "merge options", "normal_neighbors must be >= 3");
  if (!(std::isfinite(scan_icp_voxel) && scan_icp_voxel > 0.0)) {
    throw Error("", "merge options", "scan_icp_voxel must be finite and > 0");
  }
  if (scan_icp_source_points < 1) {
    throw Error("", "merge options", "scan_icp_source_points must be >= 1");
  }
  if (scan_icp_rounds < 0) throw Error("", "merge options", "scan_icp_rounds must be >= 0");
  if (!(std::isfinite(max_track_distance) && max_track_distance >= 0.0)) {
    throw Error("", "merge options", "max_track_distance must be finite and >= 0");
  }
}

nlohmann::json MergeOptions::ToJson() const {
  return {{"start", ToString(start)},
          {"omega_from", ToString(omega_from)},
          {"max_track_distance", max_track_distance},
          {"omega", solver.omega},
          {"cost_ratio", solver.cost_ratio},
          {"huber_delta", solver.huber_delta},
          {"camera_center_sigma", solver.camera_center_sigma},
          {"camera_rotation_sigma_deg", solver.camera_rotation_sigma_deg},
          {"station_center_tolerance", solver.station_center_tolerance},
          {"min_camera_observations", solver.min_camera_observations},
          {"reprojection_sigma_px", solver.reprojection_sigma_px},
          {"space_sigma_base", solver.space_sigma_base},
          {"space_sigma_per_metre", solver.space_sigma_per_metre},
          {"space_sigma_match_px", solver.space_sigma_match_px},
          {"refine_scans", solver.refine_scans},
          {"max_num_iterations", solver.max_num_iterations},
          {"function_tolerance", solver.function_tolerance},
          {"gradient_tolerance", solver.gradient_tolerance},
          {"parameter_tolerance", solver.parameter_tolerance},
          {"linear_solver", optimize::ToString(solver.linear_solver)},
          {"max_images_dense_schur", solver.max_images_dense_schur},
          {"max_images_sparse_schur", solver.max_images_sparse_schur},
          {"icp",
           {{"max_iterations", icp.max_iterations},
            {"max_distance", icp.max_distance},
            {"trim_fraction", icp.trim_fraction},
            {"min_motion", icp.min_motion},
            {"min_pairs", icp.min_pairs},
            {"normal_neighbors", normal_neighbors},
            {"scan_voxel", scan_icp_voxel},
            {"scan_source_points", scan_icp_source_points},
            {"scan_rounds", scan_icp_rounds}}}};
}

MergeInputs LoadMergeInputs(const Workspace& workspace) {
  MergeInputs inputs;
  inputs.workspace = workspace.root();
  inputs.model = geom::ReadColmapModel(workspace.sparse().string());
  const std::vector<ScanEntry> entries = ListScans(workspace);
  std::set<std::string> names;
  for (const ScanEntry& entry : entries) names.insert(entry.name);

  if (!fs::is_directory(workspace.coarse())) {
    throw Error(workspace.coarse().string(), "", "missing: run `scanmerge register` first");
  }
  std::vector<fs::path> coarse_files;
  for (const fs::directory_entry& entry : fs::directory_iterator(workspace.coarse())) {
    const fs::path& path = entry.path();
    if (entry.is_regular_file() && path.extension() == ".json" && path.stem() != "summary") {
      coarse_files.push_back(path);
    }
  }
  std::sort(coarse_files.begin(), coarse_files.end());
  std::map<std::string, CoarseRegistration> coarse;
  for (const fs::path& path : coarse_files) {
    CoarseRegistration registration = ReadCoarseRegistration(path);
    if (names.count(registration.scan) == 0) {
      throw Error(path.string(), "scan",
                  "names scan \"" + registration.scan + "\", which scans/ does not hold");
    }
    if (registration.scan != path.stem().string()) {
      throw Error(path.string(), "scan",
                  "names scan \"" + registration.scan + "\" but the file is for \"" +
                      path.stem().string() + "\"");
    }
    coarse.emplace(registration.scan, std::move(registration));
  }

  for (const ScanEntry& entry : entries) {
    const fs::path coarse_path = workspace.coarse() / (entry.name + ".json");
    auto it = coarse.find(entry.name);
    if (it == coarse.end()) {
      throw Error(coarse_path.string(), "", "missing: run `scanmerge register` for this scan");
    }
    MergeInputs::Scan scan;
    scan.name = entry.name;
    scan.coarse = std::move(it->second);
    scan.points_path = entry.points_path;
    if (scan.coarse.status == CoarseStatus::kRegistered) {
      const fs::path matches_path = workspace.matches() / (entry.name + ".json");
      if (!fs::exists(matches_path)) {
        throw Error(matches_path.string(), "", "missing: run `scanmerge match` first");
      }
      scan.matches = ReadScanMatches(matches_path);
      const std::string file = matches_path.string();
      if (scan.matches.scan != entry.name) {
        throw Error(file, "scan",
                    "names scan \"" + scan.matches.scan + "\", expected \"" + entry.name + "\"");
      }
      if (static_cast<int>(scan.matches.correspondences.size()) != scan.coarse.correspondences) {
        throw Error(coarse_path.string(), "correspondences",
                    "counts " + std::to_string(scan.coarse.correspondences) + " but " + file +
                        " holds " + std::to_string(scan.matches.correspondences.size()));
      }
      for (const std::vector<int>* list :
           {&scan.coarse.inliers_ground, &scan.coarse.inliers_aerial}) {
        for (int index : *list) {
          const Correspondence& c = scan.matches.correspondences[index];
          if (c.image_id < 0 || c.image_id > UINT32_MAX ||
              !inputs.model.images.Contains(static_cast<uint32_t>(c.image_id))) {
            throw Error(file, CorrespondenceKey(index, "image_id"),
                        "image " + std::to_string(c.image_id) + " is not in sparse/");
          }
          if (c.source == SfmPointSource::kTrack &&
              (c.point3D_id < 0 ||
               !inputs.model.points3D.Contains(static_cast<uint64_t>(c.point3D_id)))) {
            throw Error(file, CorrespondenceKey(index, "point3D_id"),
                        "point3D " + std::to_string(c.point3D_id) + " is not in sparse/");
          }
        }
      }
    }
    inputs.scans.push_back(std::move(scan));
  }
  return inputs;
}

MergeResult ComputeMerge(const MergeInputs& inputs, const MergeOptions& options) {
  options.Check();
  const Registered registered = SelectRegistered(inputs, options);
  MergeResult result;
  result.left_out = registered.left_out;
  result.without_ransac = registered.without_ransac;
  result.reconstruction = inputs.model;
  const std::vector<optimize::SpaceCorrespondence> terms = Flatten(registered);
  optimize::GeneralizedBaOptions solver = options.solver;
  if (solver.omega < 0.0 && options.omega_from != options.start) {
    // Eq. cost at omega_from's poses: a solve of no iterations there only takes the costs.
    optimize::GeneralizedBaOptions costs_only = solver;
    costs_only.max_num_iterations = 0;
    costs_only.show_progress = false;
    geom::Reconstruction model = inputs.model;
    std::vector<geom::Sim3> poses = StartPoses(registered, registered.omega_from, options);
    const optimize::GeneralizedBaSummary at =
        Solve(costs_only, terms, &model, &poses, inputs.workspace);
    solver.omega = at.omega;
    result.omega_costs = at.initial;
  }
  std::vector<geom::Sim3> sfm_from_scan = StartPoses(registered, registered.start, options);
  result.summary = Solve(solver, terms, &result.reconstruction, &sfm_from_scan, inputs.workspace);
  if (solver.omega < 0.0) result.omega_costs = result.summary.initial;
  result.scans = Scans(registered, inputs.model, result.reconstruction, sfm_from_scan);
  FinishResult(&result, result.summary.scale);
  return result;
}

MergeResult ComputeMerge(const Workspace& workspace, const MergeOptions& options) {
  return ComputeMerge(LoadMergeInputs(workspace), options);
}

const char* ToString(MergeBaseline baseline) {
  switch (baseline) {
    case MergeBaseline::kCoarse:
      return "coarse";
    case MergeBaseline::kSimilarityIcp:
      return "similarity_icp";
    case MergeBaseline::kPointToPlaneIcp:
      return "point_to_plane_icp";
  }
  return "?";
}

MergeResult ComputeBaseline(const MergeInputs& inputs, MergeBaseline baseline,
                            const MergeOptions& options) {
  options.Check();
  const Registered registered = SelectRegistered(inputs, options);
  MergeResult result;
  result.left_out = registered.left_out;
  result.without_ransac = registered.without_ransac;
  result.reconstruction = inputs.model;
  std::vector<geom::Sim3> sfm_from_scan = registered.start;
  if (baseline == MergeBaseline::kSimilarityIcp) {
    const std::vector<Eigen::Vector3d> sfm_points = ModelPoints(inputs.model);
    for (size_t i = 0; i < registered.scans.size(); ++i) {
      const geom::Scan scan = LoadPoints(*registered.scans[i]);
      const std::span<const Eigen::Vector3f> target(scan.points.xyz);
      const geom::KdTree tree(target);
      sfm_from_scan[i] =
          optimize::SimilarityIcp(sfm_points, target, tree, sfm_from_scan[i].Inverse(), options.icp)
              .Inverse();
    }
  }
  if (baseline == MergeBaseline::kPointToPlaneIcp) {
    // Schöps et al.: the scans aligned to one another first, each downsampled with its normals.
    std::vector<std::vector<Eigen::Vector3f>> points, normals;
    for (const MergeInputs::Scan* registered_scan : registered.scans) {
      const geom::Scan scan = LoadPoints(*registered_scan);
      points.push_back(VoxelDownsample(scan.points.xyz, options.scan_icp_voxel));
      const geom::KdTree tree{std::span<const Eigen::Vector3f>(points.back())};
      normals.push_back(optimize::EstimateNormals(points.back(), tree, options.normal_neighbors));
    }
    sfm_from_scan = optimize::AlignScansToEachOther(points, normals, std::move(sfm_from_scan),
                                                    options.scan_icp_rounds,
                                                    options.scan_icp_source_points, options.icp);
    // Then the cameras (and points) refined with the aligned scans held.
    optimize::GeneralizedBaOptions held = options.solver;
    held.refine_scans = false;
    result.summary =
        Solve(held, Flatten(registered), &result.reconstruction, &sfm_from_scan, inputs.workspace);
  }
  result.scans = Scans(registered, inputs.model, result.reconstruction, sfm_from_scan);
  double log_sum = 0.0, weight = 0.0;
  for (size_t i = 0; i < sfm_from_scan.size(); ++i) {
    const double n = static_cast<double>(registered.terms[i].size());
    log_sum += n * std::log(sfm_from_scan[i].scale);
    weight += n;
  }
  FinishResult(&result, std::exp(log_sum / weight));
  return result;
}

MergeResult ComputeBaseline(const Workspace& workspace, MergeBaseline baseline,
                            const MergeOptions& options) {
  return ComputeBaseline(LoadMergeInputs(workspace), baseline, options);
}

nlohmann::json MergedScansToJson(const MergeResult& result) {
  nlohmann::json scans = nlohmann::json::array();
  for (const MergedScan& scan : result.scans) {
    scans.push_back({{"name", scan.name}, {"sfm_from_scan", Sim3ToJson(scan.sfm_from_scan)}});
  }
  return {{"format", "scanmerge-merged-1"},
          {"scale", result.scale},
          {"scans", scans},
          {"metric_from_sfm", Sim3ToJson(result.metric_from_sfm)}};
}

nlohmann::json MergeReportToJson(const MergeResult& result, const MergeOptions& options) {
  const optimize::GeneralizedBaSummary& s = result.summary;
  nlohmann::json scans = nlohmann::json::array();
  for (const MergedScan& scan : result.scans) {
    scans.push_back({{"name", scan.name},
                     {"ground", scan.ground},
                     {"aerial", scan.aerial},
                     {"laser_rms_px_before", scan.laser_rms_px_before},
                     {"laser_rms_px_after", scan.laser_rms_px_after}});
  }
  nlohmann::json left_out = nlohmann::json::array();
  for (const LeftOutScan& scan : result.left_out) {
    left_out.push_back({{"name", scan.name}, {"reason", scan.reason}});
  }
  return {{"format", "scanmerge-merge-report-2"},
          {"omega", s.omega},
          {"omega_automatic", options.solver.omega < 0.0},
          {"initial_cost_ratio", s.initial_cost_ratio},
          {"options", options.ToJson()},
          {"initial", CostsToJson(s.initial, s.omega)},
          {"final", CostsToJson(s.final, s.omega)},
          {"iterations", s.num_iterations},
          {"seconds", s.seconds},
          {"seconds_per_iteration", s.seconds_per_iteration},
          {"linear_solver", s.linear_solver},
          {"converged", s.converged},
          {"termination", s.termination},
          {"counts",
           {{"images", s.num_images},
            {"points", s.num_points},
            {"observations", s.num_observations},
            {"ground", s.num_ground},
            {"aerial", s.num_aerial},
            {"mesh_points", s.num_mesh_points},
            {"stations", s.num_stations},
            {"skipped_observations", s.num_skipped_observations}}},
          {"scale", result.scale},
          {"scans", scans},
          {"without_ransac", result.without_ransac},
          {"omega_costs", CostsToJson(result.omega_costs, s.omega)},
          {"left_out", left_out}};
}

StageOutcome RunMergeStage(const Workspace& workspace, const MergeOptions& options, bool force,
                           MergeResult* result) {
  options.Check();
  StageSpec spec;
  spec.name = "merge";
  spec.parameters = options.ToJson();
  spec.inputs = {"sparse", "scans", "matches", "coarse"};
  spec.output = "merged";
  return RunStage(workspace, spec, force, [&](const fs::path& staging) {
    MergeResult merged = ComputeMerge(workspace, options);
    geom::WriteColmapBinary(merged.reconstruction, (staging / "sparse").string());
    geom::WriteColmapText(merged.reconstruction, (staging / "sparse_txt").string());
    WriteJsonFile(staging / "scans.json", MergedScansToJson(merged));
    WriteJsonFile(staging / "report.json", MergeReportToJson(merged, options));
    if (result != nullptr) *result = std::move(merged);
  });
}

}  // namespace scanmerge::pipeline
