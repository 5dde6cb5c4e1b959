// The laser scans of a workspace: scans/<name>.ply or scans/<name>.ptx (one scan per file; PLY is
// preferred when both exist, as the simulator writes both), with an optional scans/<name>.json
// sidecar holding the field's prior pose (docs/workspace.md). Every stage names a scan by <name>,
// and a laser point by its index in the file's point order (for PTX: the measured cells, in file
// order), which is what the synthetic index maps hold.
#pragma once

#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "geom/rigid3.h"
#include "geom/scan.h"
#include "pipeline/workspace.h"

namespace scanmerge::pipeline {

struct ScanEntry {
  std::string name;
  std::filesystem::path points_path;  // the .ply or .ptx
  // The field's prior in the SfM frame (planned station position, level, compass heading): what
  // synthesis places aerial views by and what registration may check against. Absent without a
  // sidecar.
  std::optional<geom::Rigid3> sfm_from_scan_prior;
  bool indoor = false;  // from the sidecar; false when unknown
  // The synthetic world's station the scan was taken at, when the sidecar names one as an integer.
  std::optional<int64_t> station;
};

// Every scan under scans/, sorted by name. Throws scanmerge::Error when scans/ is missing or holds
// no scan, for a PTX file holding more than one scan, and for a malformed sidecar.
std::vector<ScanEntry> ListScans(const Workspace& workspace);

// The points of a scan, in its own frame, with colours and intensity when the file has them.
// Throws scanmerge::Error for a malformed file, an empty scan and a non-finite coordinate (naming
// the line or vertex, as the readers do). The prior stays in the entry: a PTX file's own
// registration matrix (world_from_scan) is in its project frame, not the SfM's.
geom::Scan LoadScan(const ScanEntry& entry);

}  // namespace scanmerge::pipeline
