#include "pipeline/surface_visibility.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <vector>

#include <gtest/gtest.h>
#include <Eigen/QR>

#include "geom/mesh.h"
#include "render/ray_caster.h"

namespace scanmerge::pipeline {
namespace {

// A 4 x 2 m wall in the plane y = 0 (x in [0, 4], z in [0, 2]), two triangles, and a 4 x 1 m
// fence in front of its lower half at y = -1.
geom::Mesh WallAndFence() {
  geom::Mesh mesh;
  mesh.vertices = {{0, 0, 0},   {4, 0, 0},  {4, 0, 2},  {0, 0, 2},
                   {-2, -1, 0}, {6, -1, 0}, {6, -1, 1}, {-2, -1, 1}};
  mesh.triangles = {{0, 1, 2}, {0, 2, 3}, {4, 5, 6}, {4, 6, 7}};
  return mesh;
}

TEST(SurfacePieces, CutEachFaceIntoItsGridAndFindThePieceOfAPoint) {
  const geom::Mesh mesh = WallAndFence();
  const SurfacePieces pieces(mesh, 0.25);
  // Face 0 has 4 m2: k = ceil(2 / 0.25) = 8, 64 pieces; the fence's faces 4 m2 too.
  EXPECT_EQ(pieces.size(), 4u * 64u);
  const std::vector<double> areas = mesh.FaceAreas();
  std::vector<double> sums(mesh.NumFaces(), 0.0);
  for (size_t k = 0; k < pieces.size(); ++k) {
    sums[pieces.face(k)] += pieces.area(k);
    EXPECT_NEAR(pieces.area(k), areas[pieces.face(k)] / 64, 1e-12);
  }
  for (size_t f = 0; f < sums.size(); ++f) EXPECT_NEAR(sums[f], areas[f], 1e-9);
  // Each centroid's barycentric coordinates name its own piece, and so does any point near it.
  for (size_t k = 0; k < pieces.size(); ++k) {
    const uint32_t f = pieces.face(k);
    const Eigen::Vector3f a = mesh.vertices[mesh.triangles[f][0]];
    const Eigen::Vector3f b = mesh.vertices[mesh.triangles[f][1]];
    const Eigen::Vector3f c = mesh.vertices[mesh.triangles[f][2]];
    // Solve centroid = a + u (b - a) + v (c - a) in the least-squares sense.
    Eigen::Matrix<float, 3, 2> m;
    m << b - a, c - a;
    const Eigen::Vector2f uv = m.colPivHouseholderQr().solve(pieces.centroid(k) - a);
    EXPECT_EQ(pieces.PieceAt(f, uv), k);
    EXPECT_EQ(pieces.PieceAt(f, uv + Eigen::Vector2f(0.01f, -0.01f)), k);
  }
  // The corners and a point past the hypotenuse stay on the face.
  EXPECT_EQ(pieces.PieceAt(0, {0, 0}), 0u);
  EXPECT_LT(pieces.PieceAt(0, {1.0f, 0.0f}), 64u);
  EXPECT_LT(pieces.PieceAt(0, {0.6f, 0.6f}), 64u);
  // One piece per face when the spacing exceeds it.
  EXPECT_EQ(SurfacePieces(mesh, 10.0).size(), 4u);
  EXPECT_THROW(SurfacePieces(mesh, 0.0), std::invalid_argument);
}

TEST(SeenPieces, TheFenceHidesTheWallsLowerHalfAndTheElevationLimitTheFoot) {
  const geom::Mesh mesh = WallAndFence();
  const render::RayCaster caster(std::span<const geom::Mesh>(&mesh, 1));
  const SurfacePieces pieces(mesh, 0.1);
  auto seen_area = [&](const std::vector<int32_t>& seen, bool wall) {
    double area = 0.0;
    for (int32_t k : seen) area += (pieces.face(k) < 2) == wall ? pieces.area(k) : 0.0;
    return area;
  };
  // From (2, -3, 1), level with the fence's top, the fence hides the wall's lower half: the ray
  // to (x, 0, z) crosses y = -1 at height 1 + 2 (z - 1) / 3, above the fence when z > 1.
  ScannerReach reach;
  reach.min_elevation_deg = -90;
  const std::vector<int32_t> seen = SeenPieces(caster, pieces, {2, -3, 1}, reach);
  EXPECT_NEAR(seen_area(seen, true), 4.0, 0.1);    // the wall's upper half, 4 of 8 m2
  EXPECT_NEAR(seen_area(seen, false), 8.0, 1e-9);  // the whole fence, its front
  EXPECT_TRUE(std::is_sorted(seen.begin(), seen.end()));
  // Out of range beyond 2.5 m: only the fence's nearest part, the disc of radius 1.5 m about
  // (2, -1, 1) on it, within the fence (0 <= z <= 1): the strip of the disc from its centre to 1 m
  // below it, h sqrt(r^2 - h^2) + r^2 asin(h / r) at h = 1, 2.76 m2.
  reach.max_range = 2.5;
  EXPECT_NEAR(seen_area(SeenPieces(caster, pieces, {2, -3, 1}, reach), false),
              std::sqrt(1.25) + 2.25 * std::asin(1 / 1.5), 0.1);
  // Down to -30 degrees only, from 0.5 m in front of the fence at its top's height: of the
  // column at x it sees the top min(1, tan(30 deg) d) m, d = hypot(x - 2, 0.5) (integrated here).
  reach = ScannerReach();
  reach.min_elevation_deg = -30;
  double expected = 0.0;
  for (int i = 0; i < 8000; ++i) {
    const double x = -2.0 + (i + 0.5) * 1e-3;
    expected += 1e-3 * std::min(1.0, std::tan(M_PI / 6) * std::hypot(x - 2.0, 0.5));
  }
  EXPECT_NEAR(expected, 6.62, 0.01);
  EXPECT_NEAR(seen_area(SeenPieces(caster, pieces, {2, -1.5f, 1}, reach), false), expected, 0.1);
  reach.min_elevation_deg = 10;
  reach.max_elevation_deg = 5;
  EXPECT_THROW(reach.Check(), std::invalid_argument);
}

}  // namespace
}  // namespace scanmerge::pipeline
