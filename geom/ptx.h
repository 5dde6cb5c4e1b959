// Leica PTX: an ASCII format holding one or more gridded laser scans, each a header followed by
// columns * rows point lines.
//
// Per scan (what the public descriptions agree on: Paul Bourke's "ptx plain text data format", the
// Spatial Analyzer manual, CloudCompare's and PDAL's readers):
//   columns                    (azimuth steps)
//   rows                       (elevation steps)
//   st1 st2 st3                scanner position, registered (world) frame
//   sx1 sx2 sx3                scanner X axis, registered frame
//   sy1 sy2 sy3                scanner Y axis
//   sz1 sz2 sz3                scanner Z axis
//   r11 r12 r13 0              4x4 registration matrix M applied to a row vector:
//   r21 r22 r23 0                [x y z 1]_world = [x y z 1]_scan * M,
//   r31 r32 r33 0              so the rotation is the transpose of the 3x3 block and the
//   translation tr1 tr2 tr3 1              is the last row x y z i  or  x y z i r g b   columns *
//   rows times, points in the scanner's own frame
// The point lines are column-major: the file lists the first column's `rows` points, then the next
// column's. Checked against CloudCompare's PTXFilter (its outer loop runs over the first header
// number, the columns, its inner loop over the rows) and Paul Bourke's example (6282 columns of 157
// rows, with neighbouring lines one elevation step apart). A cell the scanner did not measure is
// written as `0 0 0` with intensity 0.5 (and colour `0 0 0` in a coloured scan). Intensities are
// 0..1 floats, colours integers 0..255.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "geom/scan.h"
#include "geom/text_reader.h"

namespace scanmerge::geom {

// Reads the scans of a PTX file one at a time, so a file of several big scans never holds more than
// one in memory. Every malformed input throws scanmerge::Error naming the file and the line.
//
// Each scan comes out with: name "<file stem>_<index>" (index 0-based, in file order); the measured
// points in the scanner's frame (cells `0 0 0` dropped); intensity; rgb for 7-token scans;
// grid_cols = columns, grid_rows = rows and grid_index = row * columns + col for each kept point;
// world_from_scan from the registration matrix (rejected unless its 3x3 block is a rotation within
// 1e-4 and its last column is (0, 0, 0, 1)); origin_in_scan = the header's scanner position mapped
// into the scan frame (zero when the scan was exported in its own frame, as scanners do). The
// scanner axes are checked to be numbers and otherwise not kept: world_from_scan carries the
// orientation.
class PtxReader {
 public:
  // Throws scanmerge::Error when the file cannot be opened.
  explicit PtxReader(const std::string& path);

  // The next scan; false at the end of the file. An empty file is an Error, not zero scans.
  bool Next(Scan* scan);

  // Scans returned so far.
  int num_scans() const { return num_scans_; }

 private:
  void ReadHeader(uint32_t* cols, uint32_t* rows, Scan* scan);
  void ReadPoints(uint32_t cols, uint32_t rows, Scan* scan);
  // The next line, split into tokens_; Fail()s with `what` at the end of the file.
  void NextTokens(const char* what);

  TextReader reader_;
  std::string stem_;
  uint64_t file_size_ = 0;
  int num_scans_ = 0;
  std::vector<std::string_view> tokens_;
};

// All scans of the file, in file order.
std::vector<Scan> ReadPtx(const std::string& path);

// Writes the scans through AtomicFile, in order. A scan with a grid is written as its full grid,
// column-major (it reads back with its points in that order, which need not be the scan's), every
// cell without a point as `0 0 0 0.5` (plus ` 0 0 0` when the scan has colour).
// A scan without a grid is written as one column of size() rows (so it reads back with grid_cols =
// 1 and grid_index = its point order). The registration matrix is world_from_scan (identity when
// absent), the scanner position world_from_scan * origin_in_scan, the axes the columns of its
// rotation. A point without intensity is written with 0.5. Throws scanmerge::Error naming the scan
// for what PTX cannot hold: a scan with neither points nor a grid, an inconsistent scan (attribute
// sizes, grid indices out of range or repeated), and a kept point at exactly (0, 0, 0), which PTX
// reads as a missing cell.
void WritePtx(const std::string& path, const std::vector<Scan>& scans);

}  // namespace scanmerge::geom
