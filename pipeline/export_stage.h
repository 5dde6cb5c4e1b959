// `scanmerge export`: the workspace as files that viewers open (docs/workspace.md, export/).
//
//   export/scene.glb      glTF 2.0 (render/gltf_writer.h): the SfM points and every scan's laser
//                         points as POINTS with COLOR_0 (laser points decimated to a budget shared
//                         by the scans in proportion to their sizes, each scan one node carrying
//                         its sfm_from_scan), the SfM mesh, the captured cameras (glTF cameras plus
//                         one line set of their frusta), the potential and planned stations as
//                         markers; node names are the workspace's names, metadata in `extras`.
//   export/merged.ply     binary PLY of every SfM point and every laser point (all of them) in
//                         the SfM frame: x y z, red green blue, `source` (uchar: 0 SfM, 1 laser),
//                         `scan_id` (int: index of the scan in name order, -1 for SfM points).
//   export/scans/<scan>.ply  each scan in the SfM frame (colour, intensity where it has them).
//   export/scans.mlp      MeshLab project: each scan with its 4x4 sfm_from_scan, pointing at the
//                         scan's own PLY under scans/ (../scans/<scan>.ply); a PTX-only scan
//                         points at export/scans/<scan>.ply with the identity instead.
//   export/sparse/        the refined COLMAP model (binary), when merged/ exists.
//   export/summary.json   what was written and where each scan's transform came from.
//   export/report.html    the workspace's HTML report (pipeline/report_html.h).
//   export/compare/       kept from the previous export (written by `scanmerge compare`).
//
// Each scan's transform is the best the workspace has: merged/scans.json, else a registered
// coarse/<scan>.json, else the sidecar's prior, else none (identity, with a note).
#pragma once

#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include "geom/rigid3.h"
#include "pipeline/scan_set.h"
#include "pipeline/stage.h"
#include "pipeline/workspace.h"

namespace scanmerge::pipeline {

// Where a scan's sfm_from_scan came from.
enum class PlacementSource { kMerged, kCoarse, kPrior, kNone };
const char* PlacementSourceName(PlacementSource source);

struct ScanPlacement {
  std::string scan;
  PlacementSource source = PlacementSource::kNone;
  geom::Sim3 sfm_from_scan;
};

// The placement of each scan (same order as `scans`). Throws scanmerge::Error for a malformed
// merged/scans.json or coarse/<scan>.json, naming the file and the key.
std::vector<ScanPlacement> PlaceScans(const Workspace& workspace,
                                      const std::vector<ScanEntry>& scans);

// merged/sparse when it holds a model, else sparse/.
std::filesystem::path ModelFolder(const Workspace& workspace);

struct ExportOptions {
  bool sfm = true;       // SfM points (scene.glb, merged.ply)
  bool scans = true;     // laser points (scene.glb, merged.ply, scans/, scans.mlp)
  bool mesh = true;      // mesh/mesh.ply (scene.glb)
  bool cameras = true;   // captured cameras (scene.glb)
  bool stations = true;  // plan/potential.json and plan/stations.json (scene.glb)
  // Laser points in scene.glb over all scans; the PLY files keep every point.
  int64_t max_points = 2'000'000;
  bool force = false;  // run even when the manifest says the output is up to date
  // Throws scanmerge::Error (where "--max-points" / "--what") unless max_points >= 1 and something
  // is selected.
  void Check() const;
  // "sfm,scans,mesh,cameras,stations" or any subset; throws scanmerge::Error for an unknown name.
  void SetWhat(const std::string& list);
  std::vector<std::string> What() const;
};

struct ExportScanSummary {
  std::string scan;
  PlacementSource source = PlacementSource::kNone;
  int64_t points = 0;           // in the scan file
  int64_t points_in_scene = 0;  // in scene.glb after decimation
};

struct ExportSummary {
  StageOutcome outcome = StageOutcome::kRan;
  int64_t sfm_points = 0;
  int cameras = 0;
  int64_t mesh_triangles = 0;
  int potential_stations = 0;
  int planned_stations = 0;
  bool refined_model = false;  // export/sparse written
  std::vector<ExportScanSummary> scans;
  std::vector<std::string> notes;  // what was missing and what was done instead
};

// Runs the stage through RunStage. Throws scanmerge::Error for bad input (nothing is written then).
ExportSummary RunExportStage(const Workspace& workspace, const ExportOptions& options);

}  // namespace scanmerge::pipeline
