#include "geom/ply.h"

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <limits>
#include <map>
#include <random>
#include <set>
#include <stdexcept>

#include <gtest/gtest.h>

#include "geom/error.h"
#include "test_util.h"

namespace scanmerge::geom {
namespace {

// Little-endian file contents built value by value.
class LeBytes {
 public:
  explicit LeBytes(std::string_view header) : bytes_(header) {}
  template <typename T>
  LeBytes& Add(T value) {
    char raw[sizeof(T)];
    std::memcpy(raw, &value, sizeof(T));
    if constexpr (std::endian::native == std::endian::big) std::reverse(raw, raw + sizeof(T));
    bytes_.append(raw, sizeof(T));
    return *this;
  }
  const std::string& str() const { return bytes_; }

 private:
  std::string bytes_;
};

const char* FormatName(PlyFormat format) {
  switch (format) {
    case PlyFormat::kAscii:
      return "ascii";
    case PlyFormat::kBinaryLittleEndian:
      return "little";
    case PlyFormat::kBinaryBigEndian:
      return "big";
  }
  return "";
}

TEST(PlyType, NamesAndSizes) {
  EXPECT_STREQ(PlyTypeName(PlyType::kUint8), "uchar");
  EXPECT_STREQ(PlyTypeName(PlyType::kFloat64), "double");
  EXPECT_EQ(PlyTypeSize(PlyType::kInt16), 2u);
  EXPECT_EQ(PlyTypeSize(PlyType::kUint32), 4u);
  EXPECT_EQ(PlyTypeSize(PlyType::kFloat64), 8u);
}

TEST(PlyHeader, KeywordsTypesAndAliases) {
  testing::ScopedTempDir dir;
  const std::string path = dir.File("header.ply");
  const std::string header =
      "ply\r\n"
      "format binary_little_endian 1.0\r\n"
      "comment made by hand\r\n"
      "obj_info scanner 7\r\n"
      "element vertex 0\r\n"
      "property float32 x\r\nproperty float64 y\r\nproperty float z\r\n"
      "property char a\r\nproperty uint8 b\r\nproperty int16 c\r\nproperty ushort d\r\n"
      "property int32 e\r\nproperty uint f\r\n"
      "element face 0\r\n"
      "property list uint8 int32 vertex_indices\r\n"
      "end_header\r\n";
  testing::WriteText(path, header);
  const PlyHeader h = ReadPlyHeader(path);
  EXPECT_EQ(h.format, PlyFormat::kBinaryLittleEndian);
  EXPECT_EQ(h.comments, std::vector<std::string>{"made by hand"});
  EXPECT_EQ(h.obj_info, std::vector<std::string>{"scanner 7"});
  EXPECT_EQ(h.data_offset, header.size());
  EXPECT_EQ(h.num_header_lines, 17);
  ASSERT_EQ(h.elements.size(), 2u);
  const PlyElement* vertex = h.Find("vertex");
  ASSERT_NE(vertex, nullptr);
  const std::vector<PlyType> types = {PlyType::kFloat32, PlyType::kFloat64, PlyType::kFloat32,
                                      PlyType::kInt8,    PlyType::kUint8,   PlyType::kInt16,
                                      PlyType::kUint16,  PlyType::kInt32,   PlyType::kUint32};
  ASSERT_EQ(vertex->properties.size(), types.size());
  for (size_t i = 0; i < types.size(); ++i) EXPECT_EQ(vertex->properties[i].type, types[i]) << i;
  const PlyProperty& list = h.Find("face")->properties.at(0);
  EXPECT_TRUE(list.is_list);
  EXPECT_EQ(list.count_type, PlyType::kUint8);
  EXPECT_EQ(list.type, PlyType::kInt32);
  EXPECT_EQ(h.Find("edge"), nullptr);
}

// Every vertex attribute, an unknown vertex list, an unknown element with a list, a quad and a
// triangle.
TEST(PlyRead, AsciiKnownAnswer) {
  testing::ScopedTempDir dir;
  const std::string path = dir.File("a.ply");
  testing::WriteText(
      path,
      "ply\nformat ascii 1.0\ncomment hello world\n"
      "element vertex 4\n"
      "property float x\nproperty float y\nproperty float z\n"
      "property uchar red\nproperty uchar green\nproperty uchar blue\nproperty uchar alpha\n"
      "property float nx\nproperty float ny\nproperty float nz\n"
      "property list uchar float junk\n"
      "property float intensity\nproperty ushort label\n"
      "element edge 2\nproperty int vertex1\nproperty list int int path\n"
      "element face 2\nproperty uchar flags\nproperty list uchar int vertex_indices\n"
      "end_header\n"
      "0 0 0 255 0 0 128 0 0 1 2 0.5 0.25 0.1 7\n"
      "1 0 0 0 255 0 128 0 0 1 0 0.2 8\n"
      "1 1 0 0 0 255 128 0 0 1 1 9 0.3 9\n"
      "0 1 -2.5e1 10 20 30 128 0 0 -1 0 0.4 65535\n"
      "0 3 1 2 3\n"
      "1 0\n"
      "5 4 0 1 2 3\n"
      "1 3 0 2 1\n");
  const PlyData data = ReadPly(path);
  const PointCloud& points = data.points;
  ASSERT_EQ(points.size(), 4u);
  EXPECT_EQ(points.xyz[3], Eigen::Vector3f(0, 1, -25));
  ASSERT_TRUE(points.HasColors());
  EXPECT_EQ(points.rgb[0], (Rgb8{255, 0, 0}));
  EXPECT_EQ(points.rgb[3], (Rgb8{10, 20, 30}));
  ASSERT_TRUE(points.HasNormals());
  EXPECT_EQ(points.normals[3], Eigen::Vector3f(0, 0, -1));
  ASSERT_TRUE(points.HasIntensity());
  EXPECT_EQ(points.intensity, (std::vector<float>{0.1f, 0.2f, 0.3f, 0.4f}));
  ASSERT_EQ(data.scalars.size(), 1u);
  EXPECT_EQ(data.scalars[0].name, "label");
  EXPECT_EQ(data.scalars[0].type, PlyType::kUint16);
  EXPECT_EQ(data.scalars[0].values, (std::vector<float>{7, 8, 9, 65535}));
  // The quad 0 1 2 3 becomes a fan of two triangles.
  ASSERT_EQ(data.triangles.size(), 3u);
  EXPECT_EQ(data.triangles[0], Eigen::Vector3i(0, 1, 2));
  EXPECT_EQ(data.triangles[1], Eigen::Vector3i(0, 2, 3));
  EXPECT_EQ(data.triangles[2], Eigen::Vector3i(0, 2, 1));

  const Mesh mesh = ReadPlyMesh(path);
  EXPECT_EQ(mesh.NumVertices(), 4u);
  EXPECT_EQ(mesh.NumFaces(), 3u);
  EXPECT_EQ(mesh.colors.size(), 4u);
  EXPECT_EQ(mesh.normals.size(), 4u);
  EXPECT_TRUE(mesh.IsConsistent());

  const PointCloud only_points = ReadPlyPoints(path);
  EXPECT_EQ(only_points.xyz, points.xyz);
  EXPECT_EQ(only_points.intensity, points.intensity);
}

// Big endian, written out byte by byte: double coordinates, a uint-counted quad, an unknown element
// with a list between the vertices and the faces.
TEST(PlyRead, BigEndianByteByByte) {
  testing::ScopedTempDir dir;
  const std::string path = dir.File("be.ply");
  std::string bytes =
      "ply\nformat binary_big_endian 1.0\n"
      "element vertex 4\nproperty double x\nproperty double y\nproperty double z\nproperty short "
      "s\n"
      "element note 1\nproperty list ushort uchar text\n"
      "element face 1\nproperty list uint uint vertex_index\n"
      "end_header\n";
  const std::string one("\x3F\xF0\0\0\0\0\0\0", 8);             // 1.0
  const std::string zero(8, '\0');                              // 0.0
  const std::string minus_two("\xC0\0\0\0\0\0\0\0", 8);         // -2.0
  const std::string eighth("\x3F\xC0\0\0\0\0\0\0", 8);          // 0.125
  bytes += zero + zero + zero + std::string("\xFF\xFE", 2);     // s = -2
  bytes += one + zero + eighth + std::string("\x01\x00", 2);    // s = 256
  bytes += one + one + minus_two + std::string("\x00\x07", 2);  // s = 7
  bytes += zero + one + zero + std::string("\x80\x00", 2);      // s = -32768
  bytes += std::string("\x00\x03", 2) + "abc";                  // note: 3 chars
  bytes += std::string("\x00\x00\x00\x04", 4);                  // face: 4 indices
  bytes += std::string("\x00\x00\x00\x03\x00\x00\x00\x02\x00\x00\x00\x01\x00\x00\x00\x00", 16);
  testing::WriteText(path, bytes);

  const PlyData data = ReadPly(path);
  ASSERT_EQ(data.points.size(), 4u);
  EXPECT_EQ(data.points.xyz[0], Eigen::Vector3f(0, 0, 0));
  EXPECT_EQ(data.points.xyz[1], Eigen::Vector3f(1, 0, 0.125f));
  EXPECT_EQ(data.points.xyz[2], Eigen::Vector3f(1, 1, -2));
  EXPECT_EQ(data.points.xyz[3], Eigen::Vector3f(0, 1, 0));
  EXPECT_FALSE(data.points.HasColors());
  ASSERT_EQ(data.scalars.size(), 1u);
  EXPECT_EQ(data.scalars[0].type, PlyType::kInt16);
  EXPECT_EQ(data.scalars[0].values, (std::vector<float>{-2, 256, 7, -32768}));
  ASSERT_EQ(data.triangles.size(), 2u);
  EXPECT_EQ(data.triangles[0], Eigen::Vector3i(3, 2, 1));
  EXPECT_EQ(data.triangles[1], Eigen::Vector3i(3, 1, 0));
}

// Every scalar type as an extra field, each at its extremes.
TEST(PlyRead, LittleEndianAllTypes) {
  testing::ScopedTempDir dir;
  const std::string path = dir.File("types.ply");
  LeBytes bytes(
      "ply\nformat binary_little_endian 1.0\nelement vertex 2\n"
      "property float x\nproperty float y\nproperty float z\n"
      "property int8 i8\nproperty uint8 u8\nproperty int16 i16\nproperty uint16 u16\n"
      "property int32 i32\nproperty uint32 u32\nproperty float32 f32\nproperty float64 f64\n"
      "end_header\n");
  bytes.Add(1.0f).Add(2.0f).Add(3.0f);
  bytes.Add(int8_t{-128}).Add(uint8_t{255}).Add(int16_t{-32768}).Add(uint16_t{65535});
  bytes.Add(int32_t{-16777216}).Add(uint32_t{4294967295u}).Add(-0.5f).Add(1e-3);
  bytes.Add(4.0f).Add(5.0f).Add(6.0f);
  bytes.Add(int8_t{127}).Add(uint8_t{0}).Add(int16_t{32767}).Add(uint16_t{0});
  bytes.Add(int32_t{16777216}).Add(uint32_t{0}).Add(1e30f).Add(-2.0);
  testing::WriteText(path, bytes.str());

  const PlyData data = ReadPly(path);
  ASSERT_EQ(data.points.size(), 2u);
  EXPECT_EQ(data.points.xyz[1], Eigen::Vector3f(4, 5, 6));
  const std::vector<std::pair<std::string, std::vector<float>>> expected = {
      {"i8", {-128, 127}},
      {"u8", {255, 0}},
      {"i16", {-32768, 32767}},
      {"u16", {65535, 0}},
      {"i32", {-16777216, 16777216}},
      {"u32", {4294967295.0f, 0}},
      {"f32", {-0.5f, 1e30f}},
      {"f64", {static_cast<float>(1e-3), -2}}};
  ASSERT_EQ(data.scalars.size(), expected.size());
  for (size_t i = 0; i < expected.size(); ++i) {
    EXPECT_EQ(data.scalars[i].name, expected[i].first);
    EXPECT_EQ(data.scalars[i].values, expected[i].second) << expected[i].first;
  }
  EXPECT_EQ(data.scalars[7].type, PlyType::kFloat64);
}

// Properties out of the usual order with a list among them (the per-record path), float colours and
// scalar_intensity.
TEST(PlyRead, ScatteredVertexLayout) {
  testing::ScopedTempDir dir;
  const std::string path = dir.File("scattered.ply");
  LeBytes bytes(
      "ply\nformat binary_little_endian 1.0\nelement vertex 2\n"
      "property float z\nproperty float red\nproperty list uchar short ids\nproperty double x\n"
      "property float green\nproperty float scalar_intensity\nproperty float blue\nproperty float "
      "y\n"
      "end_header\n");
  bytes.Add(3.0f).Add(1.0f).Add(uint8_t{2}).Add(int16_t{5}).Add(int16_t{6}).Add(1.0).Add(0.5f);
  bytes.Add(0.75f).Add(0.0f).Add(2.0f);
  bytes.Add(-3.0f).Add(-1.0f).Add(uint8_t{0}).Add(-1.0).Add(2.0f).Add(0.25f).Add(0.2f).Add(-2.0f);
  testing::WriteText(path, bytes.str());

  const PointCloud points = ReadPlyPoints(path);
  ASSERT_EQ(points.size(), 2u);
  EXPECT_EQ(points.xyz[0], Eigen::Vector3f(1, 2, 3));
  EXPECT_EQ(points.xyz[1], Eigen::Vector3f(-1, -2, -3));
  ASSERT_TRUE(points.HasColors());
  EXPECT_EQ(points.rgb[0], (Rgb8{255, 128, 0}));  // 0.5 * 255 rounds to 128
  EXPECT_EQ(points.rgb[1], (Rgb8{0, 255, 51}));   // clamped, and 0.2 * 255 = 51
  EXPECT_EQ(points.intensity, (std::vector<float>{0.75f, 0.25f}));
}

class PlyRoundTrip : public ::testing::TestWithParam<PlyFormat> {};

PointCloud RandomCloud(size_t n, uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> coord(-1000, 1000);
  std::uniform_int_distribution<int> byte(0, 255);
  PointCloud cloud;
  for (size_t i = 0; i < n; ++i) {
    cloud.xyz.emplace_back(coord(rng), coord(rng) * 1e-6f, coord(rng) * 1e3f);
    cloud.rgb.push_back({static_cast<uint8_t>(byte(rng)), static_cast<uint8_t>(byte(rng)),
                         static_cast<uint8_t>(byte(rng))});
    cloud.normals.push_back(Eigen::Vector3f(coord(rng), coord(rng), coord(rng)).normalized());
    cloud.intensity.push_back(coord(rng) / 1000);
  }
  return cloud;
}

TEST_P(PlyRoundTrip, PointsWithEveryAttribute) {
  testing::ScopedTempDir dir;
  const std::string path = dir.File("points.ply");
  const PointCloud cloud = RandomCloud(200, 7);
  std::vector<PlyScalarField> scalars = {{"label", PlyType::kUint8, {}},
                                         {"id", PlyType::kInt32, {}},
                                         {"confidence", PlyType::kFloat32, {}},
                                         {"range", PlyType::kFloat64, {}}};
  for (size_t i = 0; i < cloud.size(); ++i) {
    scalars[0].values.push_back(static_cast<float>(i % 256));
    scalars[1].values.push_back(-static_cast<float>(i) * 1000);
    scalars[2].values.push_back(cloud.intensity[i] / 3);
    scalars[3].values.push_back(cloud.xyz[i].norm());
  }
  PlyWriteOptions options;
  options.format = GetParam();
  options.comments = {"round trip", ""};
  WritePly(path, cloud, scalars, options);

  const PlyHeader header = ReadPlyHeader(path);
  EXPECT_EQ(header.format, GetParam());
  EXPECT_EQ(header.comments, options.comments);
  const PlyData back = ReadPly(path);
  EXPECT_EQ(back.points.xyz, cloud.xyz);
  EXPECT_EQ(back.points.rgb, cloud.rgb);
  EXPECT_EQ(back.points.normals, cloud.normals);
  EXPECT_EQ(back.points.intensity, cloud.intensity);
  ASSERT_EQ(back.scalars.size(), scalars.size());
  for (size_t i = 0; i < scalars.size(); ++i) {
    EXPECT_EQ(back.scalars[i].name, scalars[i].name);
    EXPECT_EQ(back.scalars[i].type, scalars[i].type);
    EXPECT_EQ(back.scalars[i].values, scalars[i].values) << scalars[i].name;
  }
  EXPECT_TRUE(back.triangles.empty());
}

TEST_P(PlyRoundTrip, PlainPoints) {
  testing::ScopedTempDir dir;
  const std::string path = dir.File("plain.ply");
  PointCloud cloud;
  cloud.xyz = RandomCloud(50, 3).xyz;
  PlyWriteOptions options;
  options.format = GetParam();
  WritePly(path, cloud, {}, options);
  const PlyData back = ReadPly(path);
  EXPECT_EQ(back.points.xyz, cloud.xyz);
  EXPECT_FALSE(back.points.HasColors());
  EXPECT_FALSE(back.points.HasNormals());
  EXPECT_FALSE(back.points.HasIntensity());
  EXPECT_TRUE(back.scalars.empty());
}

TEST_P(PlyRoundTrip, Mesh) {
  testing::ScopedTempDir dir;
  const std::string path = dir.File("mesh.ply");
  Mesh mesh;
  mesh.vertices = {{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0.1f}};
  mesh.triangles = {{0, 1, 2}, {0, 2, 3}};
  mesh.colors = {{1, 2, 3}, {4, 5, 6}, {7, 8, 9}, {250, 251, 252}};
  mesh.normals = {{0, 0, 1}, {0, 0, 1}, {0, 0.6f, 0.8f}, {0, 0, -1}};
  PlyWriteOptions options;
  options.format = GetParam();
  WritePly(path, mesh, options);
  const Mesh back = ReadPlyMesh(path);
  EXPECT_EQ(back.vertices, mesh.vertices);
  EXPECT_EQ(back.triangles, mesh.triangles);
  EXPECT_EQ(back.colors, mesh.colors);
  EXPECT_EQ(back.normals, mesh.normals);

  Mesh bare;
  bare.vertices = mesh.vertices;
  bare.triangles = mesh.triangles;
  WritePly(path, bare, options);
  const Mesh bare_back = ReadPlyMesh(path);
  EXPECT_EQ(bare_back.vertices, bare.vertices);
  EXPECT_EQ(bare_back.triangles, bare.triangles);
  EXPECT_TRUE(bare_back.colors.empty());
  EXPECT_TRUE(bare_back.normals.empty());
}

TEST_P(PlyRoundTrip, StreamInChunksEqualsWholeRead) {
  testing::ScopedTempDir dir;
  const std::string path = dir.File("stream.ply");
  const PointCloud cloud = RandomCloud(101, 11);
  std::vector<PlyScalarField> scalars = {{"tag", PlyType::kInt16, {}}};
  for (size_t i = 0; i < cloud.size(); ++i) scalars[0].values.push_back(static_cast<float>(i) - 50);
  PlyWriteOptions options;
  options.format = GetParam();
  WritePly(path, cloud, scalars, options);

  const PlyData whole = ReadPly(path);
  PlyVertexStream stream(path);
  EXPECT_EQ(stream.header().format, GetParam());
  EXPECT_EQ(stream.remaining(), 101u);
  PointCloud joined;
  std::vector<float> tags;
  PointCloud chunk;
  std::vector<PlyScalarField> chunk_scalars;
  std::vector<size_t> sizes;
  while (const size_t n = stream.Next(25, &chunk, &chunk_scalars)) {
    sizes.push_back(n);
    ASSERT_EQ(chunk.size(), n);
    ASSERT_TRUE(chunk.IsConsistent());
    ASSERT_EQ(chunk_scalars.size(), 1u);
    joined.xyz.insert(joined.xyz.end(), chunk.xyz.begin(), chunk.xyz.end());
    joined.rgb.insert(joined.rgb.end(), chunk.rgb.begin(), chunk.rgb.end());
    joined.normals.insert(joined.normals.end(), chunk.normals.begin(), chunk.normals.end());
    joined.intensity.insert(joined.intensity.end(), chunk.intensity.begin(), chunk.intensity.end());
    tags.insert(tags.end(), chunk_scalars[0].values.begin(), chunk_scalars[0].values.end());
  }
  EXPECT_EQ(sizes, (std::vector<size_t>{25, 25, 25, 25, 1}));
  EXPECT_EQ(stream.remaining(), 0u);
  EXPECT_EQ(joined.xyz, whole.points.xyz);
  EXPECT_EQ(joined.rgb, whole.points.rgb);
  EXPECT_EQ(joined.normals, whole.points.normals);
  EXPECT_EQ(joined.intensity, whole.points.intensity);
  EXPECT_EQ(tags, whole.scalars[0].values);
  EXPECT_THROW(stream.Next(0, &chunk), std::invalid_argument);
}

INSTANTIATE_TEST_SUITE_P(AllFormats, PlyRoundTrip,
                         ::testing::Values(PlyFormat::kAscii, PlyFormat::kBinaryLittleEndian,
                                           PlyFormat::kBinaryBigEndian),
                         [](const ::testing::TestParamInfo<PlyFormat>& format_info) {
                           return std::string(FormatName(format_info.param));
                         });

// Elements before the vertex element (one with lists) are skipped, in both data encodings.
TEST(PlyVertexStream, SkipsElementsBeforeTheVertices) {
  testing::ScopedTempDir dir;
  const std::string header_start =
      "element camera 2\nproperty float f\nproperty list uchar int ids\n"
      "element vertex 3\nproperty float x\nproperty float y\nproperty float z\nend_header\n";
  const std::string ascii = dir.File("ascii.ply");
  testing::WriteText(
      ascii, "ply\nformat ascii 1.0\n" + header_start + "500 2 7 8\n600 0\n1 2 3\n4 5 6\n7 8 9\n");
  LeBytes bytes("ply\nformat binary_little_endian 1.0\n" + header_start);
  bytes.Add(500.0f).Add(uint8_t{2}).Add(int32_t{7}).Add(int32_t{8});
  bytes.Add(600.0f).Add(uint8_t{0});
  for (int i = 1; i <= 9; ++i) bytes.Add(static_cast<float>(i));
  const std::string binary = dir.File("binary.ply");
  testing::WriteText(binary, bytes.str());

  for (const std::string& path : {ascii, binary}) {
    SCOPED_TRACE(path);
    PlyVertexStream stream(path);
    PointCloud chunk;
    ASSERT_EQ(stream.Next(2, &chunk), 2u);
    EXPECT_EQ(chunk.xyz[1], Eigen::Vector3f(4, 5, 6));
    ASSERT_EQ(stream.Next(2, &chunk), 1u);
    EXPECT_EQ(chunk.xyz[0], Eigen::Vector3f(7, 8, 9));
    EXPECT_EQ(stream.Next(2, &chunk), 0u);
    EXPECT_TRUE(chunk.empty());
    EXPECT_EQ(ReadPlyPoints(path).size(), 3u);
  }
}

TEST(PlyWrite, RejectsWhatCannotBeReadBack) {
  testing::ScopedTempDir dir;
  const std::string path = dir.File("out.ply");
  PointCloud cloud;
  cloud.xyz = {{0, 0, 0}, {1, 1, 1}};
  EXPECT_THROW(WritePly(path, cloud, {{"label", PlyType::kUint8, {1}}}), Error);        // size
  EXPECT_THROW(WritePly(path, cloud, {{"label", PlyType::kUint8, {1, 256}}}), Error);   // range
  EXPECT_THROW(WritePly(path, cloud, {{"label", PlyType::kInt32, {1, 0.5f}}}), Error);  // fraction
  EXPECT_THROW(WritePly(path, cloud, {{"red", PlyType::kUint8, {1, 2}}}), Error);       // taken
  EXPECT_THROW(WritePly(path, cloud, {{"a b", PlyType::kUint8, {1, 2}}}), Error);       // blank
  EXPECT_THROW(
      WritePly(path, cloud, {{"a", PlyType::kUint8, {1, 2}}, {"a", PlyType::kUint8, {1, 2}}}),
      Error);  // repeated
  PlyWriteOptions options;
  options.comments = {"two\nlines"};
  EXPECT_THROW(WritePly(path, cloud, {}, options), Error);
  cloud.xyz[1].y() = std::numeric_limits<float>::quiet_NaN();
  EXPECT_THROW(WritePly(path, cloud), Error);
  EXPECT_FALSE(std::filesystem::exists(path));
  Mesh mesh;
  mesh.vertices = {{0, 0, 0}};
  mesh.triangles = {{0, 0, 1}};
  EXPECT_THROW(WritePly(path, mesh), Error);
  EXPECT_FALSE(std::filesystem::exists(path));
}

// The bad-input corpus: each file fails where it was made to fail, with the file named.
TEST(PlyRead, BadInputCorpus) {
  const std::map<std::string, std::pair<std::string, std::string>> expected = {
      {"not_ply.ply", {"line 1", "not a PLY file"}},
      {"unknown_format.ply", {"line 2", "unknown format"}},
      {"unknown_type.ply", {"line 5", "unknown property type 'float128'"}},
      {"list_float_count.ply", {"line 8", "list count type 'float'"}},
      {"missing_z.ply", {"line 4", "no property z"}},
      {"no_end_header.ply", {"line 6", "before end_header"}},
      {"count_too_big_ascii.ply", {"line 3", "more than the file can hold"}},
      {"count_too_big_binary.ply", {"line 3", "more than the file can hold"}},
      {"not_a_number.ply", {"line 9", "'abc' is not a valid float"}},
      {"nan_coordinate.ply", {"line 9", "vertex 1 has a non-finite coordinate"}},
      {"truncated_line.ply", {"line 9", "line ends before vertex property z"}},
      {"truncated_vertices.ply", {"line 9", "file ends before vertex 2 of 3"}},
      {"uchar_out_of_range.ply", {"line 11", "'300' is not a valid uchar"}},
      {"face_index_out_of_range.ply", {"line 14", "face 1: vertex index 3 is out of range"}},
      {"negative_list_count.ply", {"line 13", "declares -1 items"}},
      {"trailing_data.ply", {"line 9", "data after the last element"}},
      {"too_many_values.ply", {"line 9", "4 values, more than the vertex properties declare"}},
      {"truncated_binary.ply", {"byte 184", "file ends inside vertex 1 of 2"}},
      {"absurd_list_count.ply", {"byte 207", "items of list vertex_indices"}},
      {"inf_coordinate_binary.ply", {"byte 127", "vertex 1 has a non-finite coordinate"}},
      {"face_index_out_of_range_be.ply", {"byte 242", "vertex index 3 is out of range"}},
  };
  const std::filesystem::path folder = testing::AssetsDir() / "bad" / "ply";
  std::set<std::string> seen;
  for (const auto& entry : std::filesystem::directory_iterator(folder)) {
    const std::string path = entry.path().string();
    const std::string name = entry.path().filename().string();
    SCOPED_TRACE(name);
    seen.insert(name);
    const auto it = expected.find(name);
    ASSERT_NE(it, expected.end()) << "add the new corpus file to this table";
    try {
      ReadPly(path);
      ADD_FAILURE() << "no error";
    } catch (const Error& e) {
      const std::string message = e.what();
      EXPECT_EQ(e.file(), path);
      EXPECT_NE(message.find(path), std::string::npos) << message;
      EXPECT_EQ(e.where(), it->second.first) << message;
      EXPECT_NE(message.find(it->second.second), std::string::npos) << message;
    }
  }
  EXPECT_EQ(seen.size(), expected.size());
}

// Header mistakes, each named at its line.
TEST(PlyHeader, Errors) {
  struct Case {
    std::string body;  // after "ply\n"
    std::string where;
    std::string what;
  };
  const std::string xyz = "property float x\nproperty float y\nproperty float z\n";
  const std::vector<Case> cases = {
      {"format ascii 1.0\n\nend_header\n", "line 3", "blank line"},
      {"element vertex 0\nformat ascii 1.0\nend_header\n", "line 2", "before the format line"},
      {"format ascii 1.0\nformat ascii 1.0\nend_header\n", "line 3", "a second format line"},
      {"format ascii 2.0\nend_header\n", "line 2", "unsupported PLY version"},
      {"comment only\nend_header\n", "line 3", "no format line"},
      {"format ascii 1.0\nproperty float x\nend_header\n", "line 3", "property before any element"},
      {"format ascii 1.0\nelement vertex 0\n" + xyz + "property float x\nend_header\n", "line 7",
       "a second property 'x'"},
      {"format ascii 1.0\nelement vertex 0\n" + xyz + "element vertex 0\nend_header\n", "line 7",
       "a second element 'vertex'"},
      {"format ascii 1.0\nelement vertex -1\nend_header\n", "line 3", "not a non-negative integer"},
      {"format ascii 1.0\nelement vertex 0\nproperty list uchar float x\nend_header\n", "line 4",
       "must not be a list"},
      {"format ascii 1.0\nelement vertex 0\nproperty float x y\nend_header\n", "line 4",
       "expected 'property TYPE NAME'"},
      {"format ascii 1.0\nelement vertex 0\n" + xyz +
           "element face 1\nproperty list uchar float vertex_indices\n" + "end_header\n",
       "line 8", "must be a list of integers"},
      {"format ascii 1.0\nelement vertex 0\n" + xyz +
           "element face 1\nproperty uchar flags\nend_header\n",
       "line 7", "no vertex_indices"},
      {"format ascii 1.0\nelement blob 1\nend_header\n1\n", "line 3", "records but no properties"},
      {"format ascii 1.0\nend_header extra\n", "line 3", "unexpected text after end_header"},
      {"format ascii 1.0\nelemnt vertex 0\nend_header\n", "line 3",
       "unknown header keyword 'elemnt'"},
  };
  testing::ScopedTempDir dir;
  const std::string path = dir.File("header.ply");
  for (const Case& c : cases) {
    SCOPED_TRACE(c.body);
    testing::WriteText(path, "ply\n" + c.body);
    try {
      ReadPlyHeader(path);
      ADD_FAILURE() << "no error";
    } catch (const Error& e) {
      EXPECT_EQ(e.where(), c.where) << e.what();
      EXPECT_NE(std::string(e.what()).find(c.what), std::string::npos) << e.what();
    }
  }
}

TEST(PlyRead, MissingFileAndNoVertices) {
  EXPECT_THROW(ReadPly("/nonexistent/cloud.ply"), Error);
  testing::ScopedTempDir dir;
  const std::string path = dir.File("camera.ply");
  testing::WriteText(path,
                     "ply\nformat ascii 1.0\nelement camera 1\nproperty float f\nend_header\n1\n");
  EXPECT_NO_THROW(ReadPlyHeader(path));
  try {
    ReadPly(path);
    FAIL();
  } catch (const Error& e) {
    EXPECT_EQ(e.where(), "line 5");
  }
  EXPECT_THROW(PlyVertexStream stream(path), Error);
}

}  // namespace
}  // namespace scanmerge::geom
