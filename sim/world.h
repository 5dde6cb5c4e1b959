// `scanmerge sim`: a whole synthetic workspace from the procedural temple. It writes what the field
// would give (images/, sparse/ as a COLMAP model) and, beside it, truth/: the true mesh and labels,
// true camera poses, ground stations, the SfM error model, the true surface point of every SfM
// point, 40 reference pairs, how to draw the dense ground-truth cloud from the true mesh (spacing,
// seed: too many points to store, eval streams them) and a coarse preview of it. `scanmerge scan`
// then simulates laser scans at chosen stations.
#pragma once

#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include "geom/reconstruction.h"
#include "sim/laser_scanner.h"
#include "sim/rigs.h"
#include "sim/sfm_error.h"
#include "sim/sfm_simulator.h"
#include "sim/view_renderer.h"

namespace scanmerge::sim {

struct WorldOptions {
  std::string scene = "temple";
  std::string scale = "tiny";  // tiny | small | paper
  uint64_t seed = 1;
  std::filesystem::path assets_dir;  // holds scenes/temple.json and scenes/capture.json
  int max_stations = 0;              // 0: every station of the grid; else the first n (tests)
  bool aerial = true;
  SfmErrorOptions error;
  ViewRenderOptions render;
  // Candidates for the reference pairs of the paper's Quantitative Measure, half outdoor, half
  // indoor, each half in farthest-point order: eval measures the first it finds a laser point at.
  int reference_candidates = 400;
  // A candidate lies within this of the plane of its 10 nearest SfM points (SfM units): a point a
  // surveyor can pick on the SfM cloud, on the surface it shows.
  double reference_max_plane_distance = 0.01;
  void Check() const;
};

struct WorldSummary {
  int num_ground_stations = 0;
  int num_indoor_stations = 0;
  int num_images = 0;
  size_t num_triangles = 0;
  size_t num_gt_points = 0;          // of the dense ground truth (streamed, never stored)
  size_t num_gt_preview_points = 0;  // of truth/gt_preview.ply
  SfmSummary sfm;
};

// The scene and the capture of a scale, as both `sim` and `scan` rebuild them from the seed.
struct World {
  Scene scene;
  std::vector<GroundStation> stations;
  std::vector<CapturedView> views;
  double gt_spacing = 0.0025;        // the dense ground truth (geom::SurfaceSampler)
  double gt_preview_spacing = 0.05;  // truth/gt_preview.ply
  double reference_radius = 0.06;    // eval: a laser point this close saw a reference point
  double scanner_step_deg = 0.2;
  int max_features = 2000;
};

World BuildWorld(const WorldOptions& options);

// Whether each SfM point (model order) lies within max_distance of the plane of its 10 nearest SfM
// points, all within 0.5 units: on the surface the SfM cloud shows, not floating off it, as a
// surveyor picks a reference point. Reads the SfM cloud only. The small world's SfM points lie 2 cm
// from their true places (median), but 10 % lie 0.2 m or more off, most along their rays.
std::vector<uint8_t> OnSfmSurface(const geom::Reconstruction& model, double max_distance);

// Writes the workspace (creating it). Throws scanmerge::Error if it exists and is not empty.
WorldSummary SimulateWorkspace(const WorldOptions& options, const std::filesystem::path& workspace);

struct ScanSimulationOptions {
  std::vector<int> stations;      // ground station ids to scan
  double angular_step_deg = 0.0;  // 0: the scale's default (assets/scenes/capture.json)
  PriorPoseOptions prior;
};

// Simulates laser scans at the stations of a workspace written by SimulateWorkspace (reads
// truth/world.json for scale and seed): scans/<name>.ptx (full grid) and .ply, scans/<name>.json
// with the prior pose in the SfM frame, and truth/scans.json with the true world_from_scan of every
// scan.
void SimulateScans(const std::filesystem::path& workspace, const std::filesystem::path& assets_dir,
                   const ScanSimulationOptions& options);

}  // namespace scanmerge::sim
