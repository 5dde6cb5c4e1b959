#include "geom/scan.h"

namespace scanmerge::geom {

bool Scan::IsConsistent() const {
  if (!points.IsConsistent()) return false;
  if (grid_index.empty()) return true;
  if (grid_index.size() != points.size() || grid_cols == 0) return false;
  const uint64_t cells = uint64_t{grid_rows} * grid_cols;
  for (uint32_t index : grid_index) {
    if (index >= cells) return false;
  }
  return true;
}

}  // namespace scanmerge::geom
