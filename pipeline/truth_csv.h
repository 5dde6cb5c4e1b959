// The simulator's CSV truth files (sim/world.h): truth/faces.csv and truth/points.csv.
#pragma once

#include <cstdint>
#include <filesystem>
#include <functional>
#include <limits>
#include <string>
#include <vector>

#include <Eigen/Core>

namespace scanmerge::pipeline {

// Calls row(line number, fields) for every non-empty line of a CSV file after its header, which
// must start with `header` (`shown` in the error). Throws scanmerge::Error when the file cannot be
// opened or the header differs (line 1).
void ForEachCsvRow(const std::filesystem::path& path, const std::string& header,
                   const std::string& shown,
                   const std::function<void(int64_t, const std::vector<std::string>&)>& row);

// A line of truth/points.csv: an SfM point's true surface point.
struct TruePoint {
  uint64_t point3D_id = 0;
  Eigen::Vector3d world = Eigen::Vector3d::Zero();
  int64_t face = -1;        // on the true mesh; -1 for none (a wrong-match point off every face)
  bool consistent = false;  // its track's observations all see that point
};

// Reads truth/points.csv. Throws scanmerge::Error naming the file and line for a row that is not
// an id, three finite coordinates, a face in [-1, num_faces) and 0/1.
std::vector<TruePoint> ReadTruePoints(const std::filesystem::path& path,
                                      int64_t num_faces = std::numeric_limits<int64_t>::max());

}  // namespace scanmerge::pipeline
