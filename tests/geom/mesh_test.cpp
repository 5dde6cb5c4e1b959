#include "geom/mesh.h"

#include <gtest/gtest.h>

namespace scanmerge::geom {
namespace {

// A unit square in z = 0 split into two triangles.
Mesh UnitSquare() {
  Mesh mesh;
  mesh.vertices = {{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0}};
  mesh.triangles = {{0, 1, 2}, {0, 2, 3}};
  return mesh;
}

TEST(Mesh, AreasCentresNormals) {
  const Mesh mesh = UnitSquare();
  EXPECT_DOUBLE_EQ(mesh.FaceArea(0), 0.5);
  EXPECT_DOUBLE_EQ(mesh.SurfaceArea(), 1.0);
  EXPECT_NEAR((mesh.FaceCenter(0) - Eigen::Vector3d(2.0 / 3, 1.0 / 3, 0)).norm(), 0, 1e-12);
  EXPECT_NEAR((mesh.FaceNormal(1) - Eigen::Vector3d::UnitZ()).norm(), 0, 1e-12);
  ASSERT_EQ(mesh.FaceCenters().size(), 2u);
}

TEST(Mesh, DegenerateFaceHasZeroNormal) {
  Mesh mesh;
  mesh.vertices = {{0, 0, 0}, {1, 0, 0}, {2, 0, 0}};
  mesh.triangles = {{0, 1, 2}};
  EXPECT_EQ(mesh.FaceArea(0), 0.0);
  EXPECT_EQ(mesh.FaceNormal(0), Eigen::Vector3d::Zero());
}

TEST(Mesh, Adjacency) {
  const auto adjacency = UnitSquare().FaceAdjacency();
  ASSERT_EQ(adjacency.size(), 2u);
  EXPECT_EQ(adjacency[0], std::vector<int32_t>{1});
  EXPECT_EQ(adjacency[1], std::vector<int32_t>{0});
}

TEST(Mesh, AppendOffsetsIndicesAndKeepsSharedAttributes) {
  Mesh a = UnitSquare();
  a.material_ids = {1, 1};
  Mesh b = UnitSquare();
  b.material_ids = {2, 2};
  b.colors.assign(4, Rgb8{1, 2, 3});  // only b has colours: dropped
  a.Append(b);
  EXPECT_EQ(a.NumVertices(), 8u);
  EXPECT_EQ(a.triangles[3], Eigen::Vector3i(4, 6, 7));
  EXPECT_EQ(a.material_ids, (std::vector<int32_t>{1, 1, 2, 2}));
  EXPECT_TRUE(a.colors.empty());
  EXPECT_TRUE(a.IsConsistent());
}

TEST(Mesh, ConsistencyCatchesBadIndex) {
  Mesh mesh = UnitSquare();
  mesh.triangles.push_back({0, 1, 4});
  EXPECT_FALSE(mesh.IsConsistent());
}

}  // namespace
}  // namespace scanmerge::geom
