#include "geom/ptx.h"

#include <cmath>
#include <filesystem>
#include <map>
#include <random>
#include <string>

#include <gtest/gtest.h>

#include "geom/error.h"
#include "test_util.h"

namespace scanmerge::geom {
namespace {

// Two scans, hand-written. Scan 0: 2 columns x 3 rows, 'x y z i', two missing cells, registered by
// a quarter turn about z and a shift (10, 20, 30); as a row-vector matrix the rotation is
// transposed and the shift is the last row. Scan 1: 1 column x 3 rows, 'x y z i r g b', a 30 degree
// turn about x, and a scanner position that is not the translation: the scanner sat at (0, 0, 1.5)
// in the scan frame.
constexpr char kTwoScans[] =
    "2\n"
    "3\n"
    "10 20 30\n"
    "0 1 0\n"
    "-1 0 0\n"
    "0 0 1\n"
    "0 1 0 0\n"
    "-1 0 0 0\n"
    "0 0 1 0\n"
    "10 20 30 1\n"
    "1 2 3 0.1\n"        // col 0, row 0
    "0 0 0 0.5\n"        // col 0, row 1: missing
    "1.5 2.5 3.5 0.3\n"  // col 0, row 2
    "4 5 6 0.4\n"        // col 1, row 0
    "7 8 9 0.6\n"        // col 1, row 1
    "0 0 0 0.5\n"        // col 1, row 2: missing
    "1\n"
    "3\n"
    "-1.5 1.5 2.049038105676658\n"
    "1 0 0\n"
    "0 0.8660254037844386 0.5\n"
    "0 -0.5 0.8660254037844386\n"
    "1 0 0 0\n"
    "0 0.8660254037844386 0.5 0\n"
    "0 -0.5 0.8660254037844386 0\n"
    "-1.5 2.25 0.75 1\n"
    "2 0 0 0.25 255 0 10\n"
    "0 0 0 0.5 0 0 0\n"
    "0 1 -1 0.75 1 2 3\n";

// The registration matrices of kTwoScans, as written (row-vector convention).
Eigen::Matrix4d RowVectorMatrix(int scan) {
  Eigen::Matrix4d m;
  if (scan == 0) {
    m << 0, 1, 0, 0, -1, 0, 0, 0, 0, 0, 1, 0, 10, 20, 30, 1;
  } else {
    const double c = 0.8660254037844386;
    m << 1, 0, 0, 0, 0, c, 0.5, 0, 0, -0.5, c, 0, -1.5, 2.25, 0.75, 1;
  }
  return m;
}

Eigen::Vector3d RowVectorProduct(const Eigen::Matrix4d& m, const Eigen::Vector3f& p) {
  const Eigen::RowVector4d x(p.x(), p.y(), p.z(), 1.0);
  return (x * m).head<3>().transpose();
}

TEST(Ptx, KnownAnswerTwoScans) {
  testing::ScopedTempDir dir;
  const std::string path = dir.File("site.ptx");
  testing::WriteText(path, kTwoScans);
  const std::vector<Scan> scans = ReadPtx(path);
  ASSERT_EQ(scans.size(), 2u);

  const Scan& a = scans[0];
  EXPECT_EQ(a.name, "site_0");
  EXPECT_EQ(a.grid_cols, 2u);
  EXPECT_EQ(a.grid_rows, 3u);
  ASSERT_EQ(a.size(), 4u);
  ASSERT_TRUE(a.IsConsistent());
  EXPECT_FALSE(a.points.HasColors());
  EXPECT_EQ(a.points.xyz[0], Eigen::Vector3f(1, 2, 3));
  EXPECT_EQ(a.points.xyz[1], Eigen::Vector3f(1.5f, 2.5f, 3.5f));
  EXPECT_EQ(a.points.xyz[2], Eigen::Vector3f(4, 5, 6));
  EXPECT_EQ(a.points.xyz[3], Eigen::Vector3f(7, 8, 9));
  EXPECT_EQ(a.points.intensity, (std::vector<float>{0.1f, 0.3f, 0.4f, 0.6f}));
  // grid_index = row * columns + col.
  EXPECT_EQ(a.grid_index, (std::vector<uint32_t>{0 * 2 + 0, 2 * 2 + 0, 0 * 2 + 1, 1 * 2 + 1}));
  EXPECT_EQ(a.Row(1), 2u);
  EXPECT_EQ(a.Col(1), 0u);
  EXPECT_EQ(a.Row(3), 1u);
  EXPECT_EQ(a.Col(3), 1u);
  ASSERT_TRUE(a.world_from_scan.has_value());
  EXPECT_NEAR((*a.world_from_scan * Eigen::Vector3d(1, 0, 0) - Eigen::Vector3d(10, 21, 30)).norm(),
              0, 1e-12);
  EXPECT_NEAR(a.origin_in_scan.norm(), 0, 1e-12);

  const Scan& b = scans[1];
  EXPECT_EQ(b.name, "site_1");
  EXPECT_EQ(b.grid_cols, 1u);
  EXPECT_EQ(b.grid_rows, 3u);
  ASSERT_EQ(b.size(), 2u);
  ASSERT_TRUE(b.IsConsistent());
  EXPECT_EQ(b.points.xyz[0], Eigen::Vector3f(2, 0, 0));
  EXPECT_EQ(b.points.xyz[1], Eigen::Vector3f(0, 1, -1));
  EXPECT_EQ(b.points.intensity, (std::vector<float>{0.25f, 0.75f}));
  ASSERT_TRUE(b.points.HasColors());
  EXPECT_EQ(b.points.rgb[0], (Rgb8{255, 0, 10}));
  EXPECT_EQ(b.points.rgb[1], (Rgb8{1, 2, 3}));
  EXPECT_EQ(b.grid_index, (std::vector<uint32_t>{0, 2}));
  EXPECT_NEAR((b.origin_in_scan - Eigen::Vector3d(0, 0, 1.5)).norm(), 0, 1e-12);

  // world_from_scan * p equals the file's row-vector product [p 1] * M for every point.
  for (int s = 0; s < 2; ++s) {
    const Eigen::Matrix4d m = RowVectorMatrix(s);
    for (const Eigen::Vector3f& p : scans[s].points.xyz) {
      EXPECT_NEAR((*scans[s].world_from_scan * p.cast<double>() - RowVectorProduct(m, p)).norm(), 0,
                  1e-12)
          << "scan " << s;
    }
  }
}

TEST(Ptx, StreamingReaderReturnsOneScanAtATime) {
  testing::ScopedTempDir dir;
  const std::string path = dir.File("stream.ptx");
  testing::WriteText(path, kTwoScans);
  PtxReader reader(path);
  Scan scan;
  ASSERT_TRUE(reader.Next(&scan));
  EXPECT_EQ(scan.name, "stream_0");
  EXPECT_EQ(scan.size(), 4u);
  EXPECT_FALSE(scan.points.HasColors());
  ASSERT_TRUE(reader.Next(&scan));
  // The second scan replaces the first in the same object, attributes included.
  EXPECT_EQ(scan.name, "stream_1");
  EXPECT_EQ(scan.size(), 2u);
  EXPECT_EQ(scan.grid_index.size(), 2u);
  EXPECT_EQ(scan.points.intensity.size(), 2u);
  EXPECT_TRUE(scan.points.HasColors());
  EXPECT_EQ(reader.num_scans(), 2);
  EXPECT_FALSE(reader.Next(&scan));
  EXPECT_FALSE(reader.Next(&scan));
}

TEST(Ptx, CrLfAndBlankLinesBetweenScansAreAccepted) {
  testing::ScopedTempDir dir;
  const std::string path = dir.File("crlf.ptx");
  std::string text;
  for (const char c : std::string(kTwoScans)) {
    if (c == '\n') text += '\r';
    text += c;
  }
  const size_t second = text.find("1\r\n3\r\n");
  text.insert(second, "\r\n  \r\n");
  testing::WriteText(path, text + "\r\n\r\n");
  const std::vector<Scan> scans = ReadPtx(path);
  ASSERT_EQ(scans.size(), 2u);
  EXPECT_EQ(scans[0].size(), 4u);
  EXPECT_EQ(scans[1].points.rgb[1], (Rgb8{1, 2, 3}));
}

// A scan of `cols` x `rows` with about a third of the cells missing, random poses and values.
Scan RandomScan(uint32_t cols, uint32_t rows, bool colour, uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> coordinate(-50.0f, 50.0f);
  std::uniform_real_distribution<float> unit(0.0f, 1.0f);
  Scan scan;
  scan.grid_cols = cols;
  scan.grid_rows = rows;
  for (uint32_t cell = 0; cell < cols * rows; ++cell) {
    if (unit(rng) < 0.33f) continue;
    scan.points.xyz.emplace_back(coordinate(rng), coordinate(rng), coordinate(rng));
    scan.points.intensity.push_back(unit(rng));
    if (colour) {
      scan.points.rgb.push_back(
          {static_cast<uint8_t>(rng()), static_cast<uint8_t>(rng()), static_cast<uint8_t>(rng())});
    }
    scan.grid_index.push_back(cell);
  }
  const Eigen::Quaterniond rotation =
      Eigen::Quaterniond(unit(rng) - 0.5, unit(rng) - 0.5, unit(rng) - 0.5, unit(rng) - 0.5)
          .normalized();
  scan.world_from_scan = Rigid3(rotation, Eigen::Vector3d(1000.25, -2000.5, 42.125));
  scan.origin_in_scan = Eigen::Vector3d(0.0, 0.0, 1.5);
  return scan;
}

void ExpectSameScan(const Scan& expected, const Scan& actual) {
  EXPECT_EQ(actual.grid_cols, expected.grid_cols);
  EXPECT_EQ(actual.grid_rows, expected.grid_rows);
  // Points come back in file order (column-major), so match them by their grid cell. The writer
  // prints floats in their shortest round-trip form, so they come back bit for bit.
  ASSERT_EQ(actual.size(), expected.size());
  ASSERT_EQ(actual.grid_index.size(), actual.size());
  ASSERT_EQ(actual.points.HasColors(), expected.points.HasColors());
  std::map<uint32_t, size_t> expected_of_cell;
  for (size_t i = 0; i < expected.size(); ++i) expected_of_cell[expected.grid_index[i]] = i;
  uint32_t previous_line = 0;
  for (size_t i = 0; i < actual.size(); ++i) {
    const uint32_t cell = actual.grid_index[i];
    // Column-major file order: the line of cell (row, col) is col * rows + row.
    const uint32_t line = actual.Col(i) * actual.grid_rows + actual.Row(i);
    if (i > 0) {
      EXPECT_GT(line, previous_line);
    }
    previous_line = line;
    const auto it = expected_of_cell.find(cell);
    ASSERT_NE(it, expected_of_cell.end()) << "cell " << cell;
    EXPECT_EQ(actual.points.xyz[i], expected.points.xyz[it->second]);
    EXPECT_EQ(actual.points.intensity[i], expected.points.intensity[it->second]);
    if (expected.points.HasColors()) {
      EXPECT_EQ(actual.points.rgb[i], expected.points.rgb[it->second]);
    }
  }
  ASSERT_TRUE(actual.world_from_scan.has_value());
  const Rigid3 expected_pose = expected.world_from_scan.value_or(Rigid3());
  EXPECT_LT(AngleBetween(actual.world_from_scan->rotation, expected_pose.rotation), 1e-12);
  EXPECT_NEAR((actual.world_from_scan->translation - expected_pose.translation).norm(), 0, 1e-9);
  EXPECT_NEAR((actual.origin_in_scan - expected.origin_in_scan).norm(), 0, 1e-9);
}

TEST(Ptx, RoundTripKeepsPointsGridAndPoses) {
  testing::ScopedTempDir dir;
  const std::string path = dir.File("round.ptx");
  const std::vector<Scan> scans = {RandomScan(40, 25, /*colour=*/false, 1),
                                   RandomScan(7, 60, /*colour=*/true, 2)};
  WritePtx(path, scans);
  const std::vector<Scan> back = ReadPtx(path);
  ASSERT_EQ(back.size(), 2u);
  for (size_t s = 0; s < 2; ++s) {
    SCOPED_TRACE("scan " + std::to_string(s));
    EXPECT_EQ(back[s].name, "round_" + std::to_string(s));
    ExpectSameScan(scans[s], back[s]);
  }
}

TEST(Ptx, WritesMissingCellsAsZeroAndHalfIntensity) {
  testing::ScopedTempDir dir;
  const std::string path = dir.File("missing.ptx");
  Scan scan;
  scan.grid_cols = 2;
  scan.grid_rows = 2;
  scan.points.xyz = {{1, 2, 3}};
  scan.points.intensity = {0.25f};
  scan.points.rgb = {{4, 5, 6}};
  scan.grid_index = {1 * 2 + 0};  // row 1, col 0: the second point line
  WritePtx(path, {scan});
  EXPECT_EQ(testing::ReadBytes(path),
            "2\n2\n0 0 0\n1 0 0\n0 1 0\n0 0 1\n1 0 0 0\n0 1 0 0\n0 0 1 0\n0 0 0 1\n"
            "0 0 0 0.5 0 0 0\n1 2 3 0.25 4 5 6\n0 0 0 0.5 0 0 0\n0 0 0 0.5 0 0 0\n");
}

TEST(Ptx, ScanWithoutGridIsWrittenAsOneColumn) {
  testing::ScopedTempDir dir;
  const std::string path = dir.File("column.ptx");
  Scan scan;
  scan.points.xyz = {{1, 0, 0}, {0, 2, 0}, {0, 0, 3}};  // no intensity either: written as 0.5
  WritePtx(path, {scan});
  const std::vector<Scan> back = ReadPtx(path);
  ASSERT_EQ(back.size(), 1u);
  EXPECT_EQ(back[0].grid_cols, 1u);
  EXPECT_EQ(back[0].grid_rows, 3u);
  EXPECT_EQ(back[0].grid_index, (std::vector<uint32_t>{0, 1, 2}));
  EXPECT_EQ(back[0].points.xyz, scan.points.xyz);
  EXPECT_EQ(back[0].points.intensity, (std::vector<float>{0.5f, 0.5f, 0.5f}));
}

TEST(Ptx, GridWithoutPointsRoundTrips) {
  testing::ScopedTempDir dir;
  const std::string path = dir.File("blank.ptx");
  Scan scan;
  scan.grid_cols = 3;
  scan.grid_rows = 2;
  WritePtx(path, {scan});
  const std::vector<Scan> back = ReadPtx(path);
  ASSERT_EQ(back.size(), 1u);
  EXPECT_EQ(back[0].size(), 0u);
  EXPECT_EQ(back[0].grid_cols, 3u);
  EXPECT_EQ(back[0].grid_rows, 2u);
}

TEST(Ptx, WriterRejectsWhatPtxCannotHold) {
  testing::ScopedTempDir dir;
  const std::string path = dir.File("bad.ptx");
  Scan nothing;
  EXPECT_THROW(WritePtx(path, {nothing}), Error);

  Scan at_origin;
  at_origin.points.xyz = {{1, 1, 1}, {0, 0, 0}};
  EXPECT_THROW(WritePtx(path, {at_origin}), Error);

  Scan shared_cell;
  shared_cell.grid_cols = 2;
  shared_cell.grid_rows = 1;
  shared_cell.points.xyz = {{1, 1, 1}, {2, 2, 2}};
  shared_cell.grid_index = {1, 1};
  EXPECT_THROW(WritePtx(path, {shared_cell}), Error);

  Scan inconsistent;
  inconsistent.points.xyz = {{1, 1, 1}};
  inconsistent.points.intensity = {0.1f, 0.2f};
  EXPECT_THROW(WritePtx(path, {inconsistent}), Error);
  // Nothing was left behind.
  EXPECT_FALSE(std::filesystem::exists(path));
}

TEST(Ptx, RejectsNonRotationWithTheMatrixLine) {
  testing::ScopedTempDir dir;
  const std::string path = dir.File("scaled.ptx");
  std::string text = kTwoScans;
  // Scale scan 1's rotation by 1.01: lines 23-25 of the file.
  text.replace(text.find("1 0 0 0\n0 0.866"), 7, "1.01 0 0 0");
  testing::WriteText(path, text);
  try {
    ReadPtx(path);
    FAIL() << "expected an Error";
  } catch (const Error& e) {
    EXPECT_EQ(e.where(), "line 23") << e.what();
  }
}

// Every file of the bad-input corpus, and the line its error must name.
TEST(Ptx, BadInputCorpus) {
  const std::map<std::string, int> expected_line = {
      {"empty.ptx", 1},
      {"zero_columns.ptx", 1},
      {"zero_rows.ptx", 2},
      {"negative_rows.ptx", 2},
      {"columns_not_integer.ptx", 1},
      {"columns_two_tokens.ptx", 1},
      {"grid_beyond_index.ptx", 2},
      {"grid_larger_than_file.ptx", 1},
      {"header_truncated.ptx", 6},
      {"position_two_numbers.ptx", 3},
      {"matrix_non_number.ptx", 8},
      {"matrix_nan.ptx", 9},
      {"matrix_three_columns.ptx", 8},
      {"matrix_last_column.ptx", 7},
      {"matrix_translation_in_last_column.ptx", 7},
      {"matrix_last_row_not_one.ptx", 10},
      {"matrix_scaled.ptx", 7},
      {"matrix_sheared.ptx", 7},
      {"matrix_reflection.ptx", 7},
      {"truncated_points.ptx", 14},
      {"truncated_second_scan.ptx", 25},
      {"non_number_point.ptx", 12},
      {"trailing_garbage_in_number.ptx", 11},
      {"wrong_token_count.ptx", 11},
      {"missing_point_three_tokens.ptx", 12},
      {"point_nan.ptx", 12},
      {"point_inf.ptx", 11},
      {"intensity_nan.ptx", 12},
      {"point_overflows_float.ptx", 12},
      {"colour_256.ptx", 12},
      {"colour_negative.ptx", 11},
      {"colour_float.ptx", 12},
      {"mixed_4_and_7_tokens.ptx", 13},
      {"mixed_7_and_4_tokens.ptx", 12},
      {"garbage_after_scan.ptx", 13},
      {"partial_header_after_scan.ptx", 14},
  };
  size_t tested = 0;
  for (const auto& entry :
       std::filesystem::directory_iterator(testing::AssetsDir() / "bad" / "ptx")) {
    const std::string path = entry.path().string();
    const std::string name = entry.path().filename().string();
    SCOPED_TRACE(name);
    const auto line = expected_line.find(name);
    ASSERT_NE(line, expected_line.end()) << "a corpus file without an expected line";
    try {
      ReadPtx(path);
      ADD_FAILURE() << "read without an Error";
    } catch (const Error& e) {
      const std::string message = e.what();
      EXPECT_NE(message.find(path), std::string::npos) << message;
      EXPECT_NE(message.find("line "), std::string::npos) << message;
      EXPECT_EQ(e.where(), "line " + std::to_string(line->second)) << message;
    }
    ++tested;
  }
  EXPECT_EQ(tested, expected_line.size());
}

}  // namespace
}  // namespace scanmerge::geom
