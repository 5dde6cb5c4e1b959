// A terrestrial laser scan: points in the scan's own frame (the scanner's origin and axes),
// optionally the row/column of each point in the scanner's grid, and the prior pose the field gave
// it.
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "geom/point_cloud.h"
#include "geom/rigid3.h"

namespace scanmerge::geom {

struct Scan {
  std::string name;
  PointCloud points;  // point_in_scan
  // Scanner centre in the scan frame: zero for a scan in its own frame, elsewhere for a scan
  // exported in a project frame.
  Eigen::Vector3d origin_in_scan = Eigen::Vector3d::Zero();
  // Grid of the scanner (columns = azimuth steps, rows = elevation steps); 0 when unknown.
  uint32_t grid_rows = 0;
  uint32_t grid_cols = 0;
  // Per point, row * grid_cols + col; empty when there is no grid.
  std::vector<uint32_t> grid_index;
  // The pose from the field (planned station, compass), if any.
  std::optional<Rigid3> world_from_scan;

  size_t size() const { return points.size(); }
  bool HasGrid() const { return !grid_index.empty(); }
  uint32_t Row(size_t i) const { return grid_index[i] / grid_cols; }
  uint32_t Col(size_t i) const { return grid_index[i] % grid_cols; }
  bool IsConsistent() const;
};

}  // namespace scanmerge::geom
