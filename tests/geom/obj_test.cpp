#include "geom/obj.h"

#include <filesystem>
#include <map>
#include <string>

#include <gtest/gtest.h>

#include "geom/error.h"
#include "test_util.h"

namespace scanmerge::geom {
namespace {

Mesh ReadText(const testing::ScopedTempDir& dir, const std::string& text) {
  const std::string path = dir.File("mesh.obj");
  testing::WriteText(path, text);
  return ReadObj(path);
}

TEST(Obj, QuadAndPentagonAreFanTriangulated) {
  testing::ScopedTempDir dir;
  const Mesh mesh = ReadText(dir,
                             "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv -1 0.5 0\n"
                             "f 1 2 3 4\n"
                             "f 1 4 5 2 3\n");
  ASSERT_EQ(mesh.NumVertices(), 5u);
  ASSERT_EQ(mesh.NumFaces(), 5u);
  EXPECT_EQ(mesh.triangles[0], Eigen::Vector3i(0, 1, 2));
  EXPECT_EQ(mesh.triangles[1], Eigen::Vector3i(0, 2, 3));
  EXPECT_EQ(mesh.triangles[2], Eigen::Vector3i(0, 3, 4));
  EXPECT_EQ(mesh.triangles[3], Eigen::Vector3i(0, 4, 1));
  EXPECT_EQ(mesh.triangles[4], Eigen::Vector3i(0, 1, 2));
  EXPECT_EQ(mesh.vertices[4], Eigen::Vector3f(-1, 0.5f, 0));
  EXPECT_DOUBLE_EQ(mesh.FaceArea(0) + mesh.FaceArea(1), 1.0);
  EXPECT_TRUE(mesh.uvs.empty());
  EXPECT_TRUE(mesh.normals.empty());
  EXPECT_TRUE(mesh.colors.empty());
  EXPECT_TRUE(mesh.material_ids.empty());
}

TEST(Obj, NegativeIndicesAreRelativeToWhatCameBefore) {
  testing::ScopedTempDir dir;
  const Mesh mesh = ReadText(dir,
                             "v 0 0 0\nv 1 0 0\nv 1 1 0\n"
                             "f -3 -2 -1\n"
                             "v 0 1 0\n"
                             "f -4 -2 -1\n");
  ASSERT_EQ(mesh.NumFaces(), 2u);
  EXPECT_EQ(mesh.triangles[0], Eigen::Vector3i(0, 1, 2));
  EXPECT_EQ(mesh.triangles[1], Eigen::Vector3i(0, 2, 3));
}

TEST(Obj, VertexUsedWithTwoTexCoordsIsSplit) {
  testing::ScopedTempDir dir;
  // Vertices 1 and 3 sit on a UV seam: the second face uses them with other texture coordinates.
  const Mesh mesh = ReadText(dir,
                             "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\n"
                             "vt 0 0\nvt 0.5 0\nvt 0.5 1\nvt 1 1\nvt 1 0\n"
                             "f 1/1 2/2 3/3\n"
                             "f 1/5 3/4 4/4\n"
                             "f 3/3 1/5 4/4\n");
  // Four file vertices plus one split each for v1 (with vt5) and v3 (with vt4).
  ASSERT_EQ(mesh.NumVertices(), 6u);
  ASSERT_EQ(mesh.uvs.size(), 6u);
  EXPECT_EQ(mesh.triangles[0], Eigen::Vector3i(0, 1, 2));
  EXPECT_EQ(mesh.triangles[1], Eigen::Vector3i(4, 5, 3));
  EXPECT_EQ(mesh.triangles[2], Eigen::Vector3i(2, 4, 3));
  EXPECT_EQ(mesh.vertices[4], mesh.vertices[0]);
  EXPECT_EQ(mesh.vertices[5], mesh.vertices[2]);
  EXPECT_EQ(mesh.uvs[0], Eigen::Vector2f(0, 0));
  EXPECT_EQ(mesh.uvs[1], Eigen::Vector2f(0.5f, 0));
  EXPECT_EQ(mesh.uvs[2], Eigen::Vector2f(0.5f, 1));
  EXPECT_EQ(mesh.uvs[3], Eigen::Vector2f(1, 1));
  EXPECT_EQ(mesh.uvs[4], Eigen::Vector2f(1, 0));
  EXPECT_EQ(mesh.uvs[5], Eigen::Vector2f(1, 1));
  EXPECT_TRUE(mesh.IsConsistent());
}

TEST(Obj, NormalsAndBothFormsWithSplitByNormal) {
  testing::ScopedTempDir dir;
  const Mesh mesh = ReadText(dir,
                             "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\n"
                             "vn 0 0 1\nvn 1 0 0\n"
                             "f 1//1 2//1 3//1\n"
                             "f 1//2 3//2 4//2\n");
  ASSERT_EQ(mesh.NumVertices(), 6u);  // v1 and v3 split by their second normal
  ASSERT_EQ(mesh.normals.size(), 6u);
  EXPECT_TRUE(mesh.uvs.empty());
  EXPECT_EQ(mesh.triangles[1], Eigen::Vector3i(4, 5, 3));
  EXPECT_EQ(mesh.normals[0], Eigen::Vector3f(0, 0, 1));
  EXPECT_EQ(mesh.normals[3], Eigen::Vector3f(1, 0, 0));
  EXPECT_EQ(mesh.normals[4], Eigen::Vector3f(1, 0, 0));

  const Mesh full = ReadText(dir,
                             "v 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0.25 0.75\nvn 0 0 1\n"
                             "f 1/1/1 2/1/1 3/1/1\n");
  ASSERT_EQ(full.NumVertices(), 3u);
  EXPECT_EQ(full.uvs[2], Eigen::Vector2f(0.25f, 0.75f));
  EXPECT_EQ(full.normals[1], Eigen::Vector3f(0, 0, 1));
}

TEST(Obj, CornersWithoutTexCoordGetZeroUv) {
  testing::ScopedTempDir dir;
  const Mesh mesh = ReadText(dir,
                             "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\nvt 0.5 0.5\n"
                             "f 1/1 2/1 3/1\n"
                             "f 2 4 3\n");
  ASSERT_EQ(mesh.NumVertices(), 6u);  // v2 and v3 again without vt; v4 never had one
  EXPECT_EQ(mesh.uvs[1], Eigen::Vector2f(0.5f, 0.5f));
  EXPECT_EQ(mesh.uvs[3], Eigen::Vector2f(0, 0));
  EXPECT_EQ(mesh.uvs[4], Eigen::Vector2f(0, 0));
  EXPECT_EQ(mesh.triangles[1], Eigen::Vector3i(4, 3, 5));
}

TEST(Obj, MaterialIdsInOrderOfFirstAppearance) {
  testing::ScopedTempDir dir;
  const Mesh mesh = ReadText(dir,
                             "mtllib scene.mtl\n"
                             "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\n"
                             "f 1 2 3\n"
                             "usemtl stone\n"
                             "f 2 4 3\n"
                             "usemtl wood\n"
                             "f 1 2 4 3\n"
                             "usemtl stone\n"
                             "f 3 2 1\n");
  EXPECT_EQ(mesh.material_ids, (std::vector<int32_t>{-1, 0, 1, 1, 0}));
}

TEST(Obj, CommentsGroupsAndColoursOfTools) {
  testing::ScopedTempDir dir;
  const Mesh mesh = ReadText(dir,
                             "# exported by a tool\n"
                             "o thing\n"
                             "g part\n"
                             "s 1\n"
                             "v 0 0 0 1 0 0  # red\n"
                             "v\t1 0 0\t0 1 0\n"
                             "v 0 1 0 0 0 0.5\n"
                             "\n"
                             "s off\n"
                             "f 1 2 3 # a face\n");
  ASSERT_EQ(mesh.NumVertices(), 3u);
  ASSERT_EQ(mesh.NumFaces(), 1u);
  ASSERT_EQ(mesh.colors.size(), 3u);
  EXPECT_EQ(mesh.colors[0], (Rgb8{255, 0, 0}));
  EXPECT_EQ(mesh.colors[1], (Rgb8{0, 255, 0}));
  EXPECT_EQ(mesh.colors[2], (Rgb8{0, 0, 128}));
}

TEST(Obj, HomogeneousWeightIsAccepted) {
  testing::ScopedTempDir dir;
  const Mesh mesh = ReadText(dir, "v 0 0 0 1\nv 1 0 0 1\nv 0 1 0 1\nf 1 2 3\n");
  EXPECT_EQ(mesh.NumVertices(), 3u);
  EXPECT_TRUE(mesh.colors.empty());
}

Mesh TexturedMesh() {
  Mesh mesh;
  mesh.vertices = {{0, 0, 0}, {1.5f, 0, 0}, {1, 1, 0.125f}, {0, 1, -3e-7f}};
  mesh.triangles = {{0, 1, 2}, {0, 2, 3}, {3, 2, 1}};
  mesh.colors = {{0, 128, 255}, {1, 2, 3}, {254, 253, 252}, {100, 100, 100}};
  mesh.normals = {{0, 0, 1}, {0, 0.6f, 0.8f}, {0, 0, 1}, {1, 0, 0}};
  mesh.uvs = {{0, 0}, {1, 0}, {1, 1}, {0.1f, 0.9f}};
  mesh.material_ids = {0, 0, 1};
  return mesh;
}

void ExpectSameMesh(const Mesh& expected, const Mesh& actual) {
  EXPECT_EQ(actual.vertices, expected.vertices);
  EXPECT_EQ(actual.triangles, expected.triangles);
  EXPECT_EQ(actual.colors, expected.colors);
  EXPECT_EQ(actual.normals, expected.normals);
  EXPECT_EQ(actual.uvs, expected.uvs);
  EXPECT_EQ(actual.material_ids, expected.material_ids);
}

TEST(Obj, RoundTripWithEveryAttribute) {
  testing::ScopedTempDir dir;
  const std::string path = dir.File("textured.obj");
  const Mesh mesh = TexturedMesh();
  WriteObj(path, mesh);
  ExpectSameMesh(mesh, ReadObj(path));
}

TEST(Obj, RoundTripOfEachCornerForm) {
  testing::ScopedTempDir dir;
  for (int form = 0; form < 4; ++form) {
    SCOPED_TRACE("form " + std::to_string(form));
    Mesh mesh = TexturedMesh();
    mesh.colors.clear();
    mesh.material_ids.clear();
    if ((form & 1) == 0) mesh.uvs.clear();
    if ((form & 2) == 0) mesh.normals.clear();
    const std::string path = dir.File("form" + std::to_string(form) + ".obj");
    WriteObj(path, mesh);
    ExpectSameMesh(mesh, ReadObj(path));
  }
}

TEST(Obj, WriterRenumbersMaterialsAndRejectsUnsetting) {
  testing::ScopedTempDir dir;
  const std::string path = dir.File("materials.obj");
  Mesh mesh = TexturedMesh();
  mesh.material_ids = {-1, 7, 3};
  WriteObj(path, mesh);
  EXPECT_EQ(ReadObj(path).material_ids, (std::vector<int32_t>{-1, 0, 1}));
  EXPECT_NE(testing::ReadBytes(path).find("usemtl material_7\n"), std::string::npos);

  mesh.material_ids = {2, -1, 2};
  const std::string bad = dir.File("unset.obj");
  EXPECT_THROW(WriteObj(bad, mesh), Error);
  EXPECT_FALSE(std::filesystem::exists(bad));

  mesh.material_ids = {0};
  EXPECT_THROW(WriteObj(bad, mesh), Error);
}

// Every file of the bad-input corpus, and the line its error must name.
TEST(Obj, BadInputCorpus) {
  const std::map<std::string, int> expected_line = {
      {"empty.obj", 1},
      {"comments_only.obj", 2},
      {"index_zero.obj", 4},
      {"index_out_of_range.obj", 4},
      {"negative_index_out_of_range.obj", 4},
      {"forward_reference.obj", 1},
      {"texture_index_out_of_range.obj", 5},
      {"texture_index_zero.obj", 5},
      {"normal_index_out_of_range.obj", 5},
      {"non_number_vertex.obj", 2},
      {"nan_vertex.obj", 3},
      {"inf_normal.obj", 4},
      {"nan_texcoord.obj", 4},
      {"vertex_two_values.obj", 1},
      {"vertex_five_values.obj", 3},
      {"normal_two_values.obj", 4},
      {"face_two_corners.obj", 4},
      {"face_empty_texture_index.obj", 4},
      {"face_four_indices.obj", 6},
      {"face_non_integer_index.obj", 4},
      {"face_missing_vertex_index.obj", 5},
      {"colour_out_of_range.obj", 2},
      {"colour_on_some_vertices.obj", 3},
      {"unsupported_statement.obj", 4},
      {"usemtl_without_name.obj", 4},
  };
  size_t tested = 0;
  for (const auto& entry :
       std::filesystem::directory_iterator(testing::AssetsDir() / "bad" / "obj")) {
    const std::string path = entry.path().string();
    const std::string name = entry.path().filename().string();
    SCOPED_TRACE(name);
    const auto line = expected_line.find(name);
    ASSERT_NE(line, expected_line.end()) << "a corpus file without an expected line";
    try {
      ReadObj(path);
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
