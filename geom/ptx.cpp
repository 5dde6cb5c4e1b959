#include "geom/ptx.h"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <filesystem>
#include <limits>
#include <system_error>

#include "geom/atomic_file.h"
#include "geom/error.h"

namespace scanmerge::geom {
namespace {

// Registration matrices come from ASCII with ~6 decimals, so R^T R is identity to ~1e-6; a matrix
// off by more than this is a scaled or sheared transform, not a registration.
constexpr double kRotationTolerance = 1e-4;
constexpr double kLastColumnTolerance = 1e-6;
// "0 0 0 0" and its newline: no point line is shorter.
constexpr uint64_t kMinPointLineBytes = 8;
constexpr uint64_t kUncheckedReserve = 1 << 20;
constexpr size_t kWriteChunk = 1 << 20;

}  // namespace

PtxReader::PtxReader(const std::string& path)
    : reader_(path), stem_(std::filesystem::path(path).stem().string()) {
  std::error_code ec;
  const uintmax_t size = std::filesystem::file_size(path, ec);
  // Without a size (a pipe) the size hint is off; truncation is still caught line by line.
  file_size_ = ec ? std::numeric_limits<uint64_t>::max() : static_cast<uint64_t>(size);
  tokens_.reserve(8);
}

void PtxReader::NextTokens(const char* what) {
  std::string_view line;
  if (!reader_.NextLine(&line)) {
    throw Error::AtLine(reader_.path(), reader_.line_number() + 1,
                        std::string("unexpected end of file: expected ") + what);
  }
  SplitTokens(line, &tokens_);
}

bool PtxReader::Next(Scan* scan) {
  // Blank lines between scans and at the end are tolerated; anything else starts a header.
  std::string_view line;
  do {
    if (!reader_.NextLine(&line)) {
      if (num_scans_ == 0) {
        throw Error::AtLine(reader_.path(), reader_.line_number() + 1,
                            "empty file: expected the column count of a PTX scan");
      }
      return false;
    }
  } while (line.find_first_not_of(" \t") == std::string_view::npos);
  SplitTokens(line, &tokens_);

  uint32_t cols = 0;
  uint32_t rows = 0;
  ReadHeader(&cols, &rows, scan);
  ReadPoints(cols, rows, scan);
  ++num_scans_;
  return true;
}

void PtxReader::ReadHeader(uint32_t* cols, uint32_t* rows, Scan* scan) {
  // The caller has split the first header line into tokens_.
  const int64_t header_line = reader_.line_number();
  auto read_count = [&](uint32_t* count, const char* what) {
    if (tokens_.size() != 1 || !ParseNumber(tokens_[0], count) || *count == 0) {
      reader_.Fail(std::string("expected the ") + what + " of a PTX scan (one integer > 0)" +
                   (tokens_.empty() ? std::string() : ", got " + Quoted(tokens_[0])));
    }
  };
  read_count(cols, "column count");
  NextTokens("the row count of a PTX scan");
  read_count(rows, "row count");
  const uint64_t cells = uint64_t{*cols} * *rows;
  if (cells > std::numeric_limits<uint32_t>::max()) {
    reader_.Fail("columns * rows = " + std::to_string(cells) +
                 " is more than a scan grid can index");
  }

  auto read_numbers = [&](int n, double* out, const char* what) {
    NextTokens(what);
    if (tokens_.size() != static_cast<size_t>(n)) {
      reader_.Fail("expected " + std::to_string(n) + " numbers (" + what + "), got " +
                   std::to_string(tokens_.size()) + " tokens");
    }
    for (int k = 0; k < n; ++k) {
      if (!ParseNumber(tokens_[k], &out[k]) || !std::isfinite(out[k])) {
        reader_.Fail(std::string("expected a finite number (") + what + "), got " +
                     Quoted(tokens_[k]));
      }
    }
  };
  double position[3];
  read_numbers(3, position, "scanner position");
  double axis[3];
  read_numbers(3, axis, "scanner X axis");
  read_numbers(3, axis, "scanner Y axis");
  read_numbers(3, axis, "scanner Z axis");

  // M applies to row vectors: [x y z 1] * M, so M's rows are the file's lines.
  Eigen::Matrix4d m;
  const int64_t matrix_line = reader_.line_number() + 1;
  for (int r = 0; r < 4; ++r) {
    double values[4];
    read_numbers(4, values, "a row of the 4x4 registration matrix");
    const double expected = r == 3 ? 1.0 : 0.0;
    if (std::abs(values[3] - expected) > kLastColumnTolerance) {
      reader_.Fail("the registration matrix's last column must be (0, 0, 0, 1); this row ends in " +
                   Quoted(tokens_[3]));
    }
    for (int c = 0; c < 4; ++c) m(r, c) = values[c];
  }
  // world_from_scan as a column-vector transform is M transposed.
  const Eigen::Matrix4d world_from_scan = m.transpose();
  const Eigen::Matrix3d rotation = world_from_scan.topLeftCorner<3, 3>();
  const double orthogonality =
      (rotation.transpose() * rotation - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff();
  const double det = rotation.determinant();
  if (!(orthogonality <= kRotationTolerance) || !(std::abs(det - 1.0) <= kRotationTolerance)) {
    throw Error::AtLine(reader_.path(), matrix_line,
                        "the 3x3 block of the registration matrix (lines " +
                            std::to_string(matrix_line) + "-" + std::to_string(matrix_line + 2) +
                            ") is not a rotation: max |R^T R - I| = " +
                            std::to_string(orthogonality) + ", det = " + std::to_string(det));
  }

  const uint64_t remaining = file_size_ - std::min(file_size_, reader_.offset());
  if (file_size_ != std::numeric_limits<uint64_t>::max() &&
      cells * kMinPointLineBytes > remaining + 1) {
    throw Error::AtLine(reader_.path(), header_line,
                        std::to_string(*cols) + " columns * " + std::to_string(*rows) +
                            " rows of point lines cannot fit in the " + std::to_string(remaining) +
                            " bytes left in the file");
  }

  scan->name = stem_ + "_" + std::to_string(num_scans_);
  scan->world_from_scan = Rigid3::FromMatrix(world_from_scan);
  scan->origin_in_scan =
      scan->world_from_scan->Inverse() * Eigen::Vector3d(position[0], position[1], position[2]);
  // Finite inputs can still overflow here (a position of -1e308 against a translation of 1e308).
  if (!scan->origin_in_scan.allFinite()) {
    throw Error::AtLine(reader_.path(), header_line,
                        "the scanner position and the registration matrix give no finite scanner "
                        "origin in the scan frame");
  }
  scan->grid_cols = *cols;
  scan->grid_rows = *rows;
}

void PtxReader::ReadPoints(uint32_t cols, uint32_t rows, Scan* scan) {
  PointCloud& points = scan->points;
  points.xyz.clear();
  points.rgb.clear();
  points.normals.clear();
  points.intensity.clear();
  scan->grid_index.clear();
  const uint64_t cells = uint64_t{cols} * rows;
  // The header's size was checked against the file; without a file size (a pipe) it was not, so
  // reserve no more than a bounded guess and let the vectors grow with what really arrives.
  const size_t reserve_count = file_size_ != std::numeric_limits<uint64_t>::max()
                                   ? cells
                                   : std::min<uint64_t>(cells, kUncheckedReserve);
  points.xyz.reserve(reserve_count);
  points.intensity.reserve(reserve_count);
  scan->grid_index.reserve(reserve_count);

  size_t tokens_per_line = 0;
  std::string_view line;
  uint32_t row = 0;
  uint32_t col = 0;
  for (uint64_t k = 0; k < cells; ++k) {
    if (!reader_.NextLine(&line)) {
      throw Error::AtLine(reader_.path(), reader_.line_number() + 1,
                          "unexpected end of file: scan " + std::to_string(num_scans_) + " has " +
                              std::to_string(k) + " of its " + std::to_string(cells) +
                              " point lines (" + std::to_string(cols) + " columns * " +
                              std::to_string(rows) + " rows)");
    }
    SplitTokens(line, &tokens_);
    if (k == 0) {
      tokens_per_line = tokens_.size();
      if (tokens_per_line != 4 && tokens_per_line != 7) {
        reader_.Fail("expected a point line 'x y z i' or 'x y z i r g b', got " +
                     std::to_string(tokens_per_line) + " tokens");
      }
      if (tokens_per_line == 7) points.rgb.reserve(reserve_count);
    } else if (tokens_.size() != tokens_per_line) {
      reader_.Fail("expected " + std::to_string(tokens_per_line) +
                   " tokens like the scan's first point line, got " +
                   std::to_string(tokens_.size()));
    }
    float v[4];
    for (int j = 0; j < 4; ++j) {
      if (!ParseNumber(tokens_[j], &v[j]) || !std::isfinite(v[j])) {
        reader_.Fail(std::string("expected a finite number (") + "xyzi"[j] + "), got " +
                     Quoted(tokens_[j]));
      }
    }
    Rgb8 rgb{};
    if (tokens_per_line == 7) {
      for (int j = 0; j < 3; ++j) {
        uint32_t c = 0;
        if (!ParseNumber(tokens_[4 + j], &c) || c > 255) {
          reader_.Fail("expected a colour channel, an integer 0..255, got " +
                       Quoted(tokens_[4 + j]));
        }
        rgb[j] = static_cast<uint8_t>(c);
      }
    }
    // A cell the scanner did not measure.
    if (!(v[0] == 0.0f && v[1] == 0.0f && v[2] == 0.0f)) {
      points.xyz.emplace_back(v[0], v[1], v[2]);
      points.intensity.push_back(v[3]);
      if (tokens_per_line == 7) points.rgb.push_back(rgb);
      scan->grid_index.push_back(row * cols + col);
    }
    if (++row == rows) {
      row = 0;
      ++col;
    }
  }
}

std::vector<Scan> ReadPtx(const std::string& path) {
  PtxReader reader(path);
  std::vector<Scan> scans;
  Scan scan;
  while (reader.Next(&scan)) scans.push_back(std::move(scan));
  return scans;
}

void WritePtx(const std::string& path, const std::vector<Scan>& scans) {
  AtomicFile file(path);
  std::string out;
  out.reserve(kWriteChunk + 256);
  constexpr uint32_t kNoPoint = std::numeric_limits<uint32_t>::max();
  std::vector<uint32_t> point_of_cell;

  for (size_t s = 0; s < scans.size(); ++s) {
    const Scan& scan = scans[s];
    auto fail = [&](const std::string& what) -> Error {
      return Error(path, "scan " + std::to_string(s) + " (" + scan.name + ")", what);
    };
    if (!scan.IsConsistent()) {
      throw fail("inconsistent scan: attribute sizes or grid indices do not match its points");
    }
    // A grid-less scan becomes one column of size() rows; a grid with no points is all missing
    // cells.
    const bool gridded =
        scan.HasGrid() || (scan.size() == 0 && scan.grid_rows > 0 && scan.grid_cols > 0);
    const uint64_t cols = gridded ? scan.grid_cols : 1;
    const uint64_t rows = gridded ? scan.grid_rows : scan.size();
    const uint64_t cells = cols * rows;
    if (cells == 0) throw fail("PTX cannot hold a scan with neither points nor a grid");
    if (cells > std::numeric_limits<uint32_t>::max()) {
      throw fail("columns * rows = " + std::to_string(cells) + " is more than PTX readers index");
    }
    point_of_cell.assign(cells, kNoPoint);
    for (size_t i = 0; i < scan.size(); ++i) {
      const uint32_t cell = gridded ? scan.grid_index[i] : static_cast<uint32_t>(i);
      if (point_of_cell[cell] != kNoPoint) {
        throw fail("points " + std::to_string(point_of_cell[cell]) + " and " + std::to_string(i) +
                   " share grid cell " + std::to_string(cell));
      }
      if (scan.points.xyz[i] == Eigen::Vector3f::Zero()) {
        throw fail("point " + std::to_string(i) +
                   " is at (0, 0, 0), which PTX reads back as a missing cell");
      }
      point_of_cell[cell] = static_cast<uint32_t>(i);
    }

    const Rigid3 world_from_scan = scan.world_from_scan.value_or(Rigid3());
    const Eigen::Matrix4d m = world_from_scan.ToMatrix4().transpose();
    const Eigen::Vector3d position = world_from_scan * scan.origin_in_scan;
    AppendNumber(&out, cols);
    out += '\n';
    AppendNumber(&out, rows);
    out += '\n';
    auto append_row = [&](const auto& values, int n) {
      for (int k = 0; k < n; ++k) {
        if (k > 0) out += ' ';
        AppendNumber(&out, values[k]);
      }
      out += '\n';
    };
    append_row(position, 3);
    // The scanner's axes in the registered frame are the rotation's columns, i.e. M's first rows.
    for (int r = 0; r < 3; ++r) append_row(m.row(r), 3);
    for (int r = 0; r < 4; ++r) append_row(m.row(r), 4);

    const bool colour = scan.points.HasColors();
    const bool intensity = scan.points.HasIntensity();
    const std::string_view missing = colour ? "0 0 0 0.5 0 0 0\n" : "0 0 0 0.5\n";
    for (uint64_t col = 0; col < cols; ++col) {
      for (uint64_t row = 0; row < rows; ++row) {
        const uint32_t i = point_of_cell[row * cols + col];
        if (i == kNoPoint) {
          out += missing;
        } else {
          const Eigen::Vector3f& p = scan.points.xyz[i];
          AppendNumber(&out, p.x());
          out += ' ';
          AppendNumber(&out, p.y());
          out += ' ';
          AppendNumber(&out, p.z());
          out += ' ';
          AppendNumber(&out, intensity ? scan.points.intensity[i] : 0.5f);
          if (colour) {
            for (uint8_t c : scan.points.rgb[i]) {
              out += ' ';
              AppendNumber(&out, c);
            }
          }
          out += '\n';
        }
        if (out.size() >= kWriteChunk) {
          file.Write(out);
          out.clear();
        }
      }
    }
  }
  file.Write(out);
  file.Commit();
}

}  // namespace scanmerge::geom
