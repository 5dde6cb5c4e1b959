// How good a plan is, on a synthetic world's truth (truth/mesh.ply, truth/faces.csv,
// truth/cameras.json): the share of hard faces (low texture or complex structure) and of all faces
// seen by some scan, by count and by area, for the planned stations and for random, uniform
// (farthest point) and pure max-coverage selections of as many scans from the same potential
// locations (issue 4's table), and of the photo-poor surface: the faces where the image-based
// reconstruction has fewer than `photo_poor_density` SfM points per m2 (truth/points.csv names
// each SfM point's true face), i.e. where the images failed, the surface the paper's A_i looks for
// (plain walls, dark halls; on `small` every dim interior is photo-poor whatever its material, and
// the labels call few of those faces hard). What a scan sees is counted piece by piece
// (pipeline/surface_visibility.h, pieces of `piece_size`) from the station's true camera centre
// (the scanner stands where the tripod stood), and a face counts by the share of it seen. The
// potential locations are SfM stations; each maps to the world station its images were taken at
// (by image name in truth/cameras.json).
#pragma once

#include <filesystem>
#include <map>
#include <span>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <nlohmann/json.hpp>

#include "pipeline/surface_visibility.h"
#include "pipeline/workspace.h"

namespace scanmerge::pipeline {

struct PlanEvaluationOptions {
  ScannerReach scanner;    // the simulated scanner's range and elevation limits
  int random_trials = 20;  // the random baseline is the mean over this many draws
  // SfM points per m2 below which a true face is photo-poor: plaster, the low-texture material,
  // gets ~0.3 on `small`, textured materials 1 to 50.
  double photo_poor_density = 0.5;
  // m: the size of the pieces a face is cut into to tell how much of it a scan sees.
  double piece_size = 0.25;
  uint64_t seed = 1;

  // Throws std::invalid_argument for a scanner that fails Check(), trials < 1, and a density or
  // spacing not finite and > 0.
  void Check() const;
};

struct PlanEvaluationRow {
  std::string method;  // "planned", "random", "uniform", "max-coverage"
  int num_scans = 0;
  double hard_share = 0.0;       // of the hard faces, seen by some scan
  double all_share = 0.0;        // of all faces
  double hard_area_share = 0.0;  // the same weighted by face area
  double all_area_share = 0.0;
  double photo_poor_area_share = 0.0;  // of the photo-poor area
  std::vector<int> world_stations;     // the picks (for random: the first draw)
};

struct PlanEvaluation {
  int64_t num_faces = 0;
  int64_t num_hard_faces = 0;
  double area = 0.0;  // m2, world frame
  double hard_area = 0.0;
  double photo_poor_area = 0.0;
  double photo_poor_density = 0.0;  // the option it was computed with
  std::vector<PlanEvaluationRow> rows;

  std::string Table() const;
  nlohmann::json ToJson() const;
};

// Each world station's centre: the mean true centre of its ground images (truth/cameras.json,
// world frame). Throws scanmerge::Error when the file is missing or malformed.
std::map<int, Eigen::Vector3d> TrueStationCenters(const std::filesystem::path& truth_cameras);

// For each group of image names, the world station (truth/cameras.json "station") most of them
// were taken at. Throws scanmerge::Error when the file is missing or malformed, or no image of a
// group is a ground image there.
std::vector<int> WorldStationsOfImages(const std::filesystem::path& truth_cameras,
                                       const std::vector<std::vector<std::string>>& groups);

// The world station ids of plan/stations.json's selected stations, in order (what `scanmerge
// scan` scans at). Throws scanmerge::Error as above, or for a missing or malformed plan.
std::vector<int> PlannedWorldStations(const Workspace& workspace);

// The table: potential station positions (SfM frame), their images, F_i and the planned
// selection, with the SfM mesh's facet areas for the max-coverage baseline.
PlanEvaluation EvaluatePlan(const Workspace& workspace,
                            std::span<const Eigen::Vector3d> potential_positions,
                            const std::vector<std::vector<std::string>>& potential_images,
                            std::span<const std::vector<int32_t>> facet_sets,
                            std::span<const double> facet_areas, std::span<const int> planned,
                            const PlanEvaluationOptions& options);

}  // namespace scanmerge::pipeline
