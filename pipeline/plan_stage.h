// `scanmerge plan`: laser scan stations from the SfM mesh, fully automatic (the paper's Sec. III-B,
// Eqs. Fi..truncation, Algorithm 1).
//
// Potential locations are the ground image stations. Ground images are taken station by station
// (45 per station in the paper, all from one tripod centre), aerial images each from their own
// centre along a flight path. So camera centres are clustered (single linkage, `station_radius`),
// and a cluster of at least `min_station_images` images is a ground station; the rest (aerial
// images, stray single shots) are not. A station's position is its images' mean centre.
//
// Indoor or outdoor: a station is indoor when most of its rays that point up (within
// `roof_cone_deg` of +z) hit the mesh within `roof_distance`: it has a roof over it. Outdoors,
// the rays up see sky, and the mesh has nothing there. The SfM frame is taken as geo-referenced
// (+z up), as the paper's SfM is through the cameras' GPS.
//
// Rays: n_r directions of Deserno's regular placement (render/camera_rays.h) from every station,
// cast as one Embree stream; F_i is the set of facets they hit, and the planner of
// optimize/scan_planner.h does the rest.
//
// Outputs in plan/ (docs/workspace.md): stations.json (selected, in order), potential.json,
// coverage.csv (scans for each t_c of the paper's Fig. t_c), plan.png (top-down map) and, when
// the workspace has truth/ (a synthetic world), baselines.json (pipeline/plan_evaluation.h).
#pragma once

#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "geom/mesh.h"
#include "geom/reconstruction.h"
#include "optimize/scan_planner.h"
#include "pipeline/plan_evaluation.h"
#include "pipeline/stage.h"
#include "pipeline/workspace.h"

namespace scanmerge::pipeline {

struct PlanStageOptions {
  double coverage_threshold = 0.125;  // t_c
  int rays = 1000;                    // n_r per location
  double facet_radius = 0.1;          // r_f, m
  double station_radius = 0.3;        // m: camera centres this close are one station
  int min_station_images = 5;         // fewer images sharing a centre: not a ground station
  double roof_cone_deg = 30.0;        // the rays that test for a roof: within this of +z
  double roof_distance = 30.0;        // m
  double roof_fraction = 0.5;         // indoor when at least this share of them hits a roof
  int threads = 0;                    // 0: every hardware thread
  PlanEvaluationOptions evaluation;   // used when the workspace has truth/
  bool force = false;

  // Throws std::invalid_argument for a t_c outside (0, 1], rays < 1, a radius, distance or angle
  // not finite and > 0 (angle <= 90), a fraction outside (0, 1], min_station_images < 1 or
  // threads < 0.
  void Check() const;
};

struct PotentialStation {
  Eigen::Vector3d position = Eigen::Vector3d::Zero();  // SfM frame: the images' mean centre
  std::vector<std::string> images;                     // names, sorted
  bool indoor = false;
  double roof_fraction = 0.0;   // share of the upward rays that hit a roof
  std::vector<int32_t> facets;  // F_i: sorted unique facet ids
  double score = 0.0;           // A_i
};

// The ground image stations of a model, ordered by their first image name. Throws
// std::invalid_argument for bad options.
std::vector<PotentialStation> FindGroundStations(const geom::Reconstruction& model,
                                                 const PlanStageOptions& options);

// Casts the rays of every station at the mesh (one Embree stream over all of them) and sets each
// station's facets, roof_fraction and indoor.
void CastStationRays(const geom::Mesh& mesh, const PlanStageOptions& options,
                     std::span<PotentialStation> stations);

// CastStationRays, then Eq. aim and Algorithm 1 (sets each station's score): the whole plan of
// one workspace, without files. `facet_values`, when given, receives a_m of every facet.
optimize::ScanPlan PlanStations(const geom::Mesh& mesh, const PlanStageOptions& options,
                                std::span<PotentialStation> stations,
                                std::vector<double>* facet_values = nullptr);

struct PlanStageSummary {
  StageOutcome outcome = StageOutcome::kRan;
  int num_potential = 0;
  int num_potential_indoor = 0;
  std::vector<int> selected;  // potential station ids in order
  int num_selected_indoor = 0;
  double coverage = 0.0;
  std::vector<optimize::CoverageCurvePoint> curve;  // the paper's Fig. t_c
  std::optional<PlanEvaluation> evaluation;         // with truth/
  double seconds = 0.0;

  std::string Summary() const;
};

// Reads sparse/ and mesh/mesh.ply, writes plan/. Throws scanmerge::Error when either is missing
// or malformed, or the model has no ground station. On a skip (up to date) only outcome is set.
PlanStageSummary RunPlanStage(const Workspace& workspace, const PlanStageOptions& options);

}  // namespace scanmerge::pipeline
