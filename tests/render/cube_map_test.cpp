#include "render/cube_map.h"

#include <array>
#include <cmath>
#include <random>
#include <stdexcept>
#include <vector>

#include <gtest/gtest.h>
#include <Eigen/Geometry>

#include "render/splat.h"

namespace scanmerge::render {
namespace {

constexpr int kSize = 64;

std::vector<SplatProjection> Projections(int size,
                                         const Eigen::Vector3d& centre = Eigen::Vector3d::Zero()) {
  std::vector<SplatProjection> projections;
  for (const SplatView& view : CubeMapViews(size, centre)) {
    projections.push_back(SplatProjection::FromView(view, SplatOptions().near_z));
  }
  return projections;
}

// The OpenGL cube-map table (OpenGL 4.6 core, Sec. 8.13), transcribed independently of
// cube_map.cpp: per face, the major axis and (sc, tc) as signed axes of r.
struct GlFace {
  int major_axis;
  double major_sign;
  int sc_axis;
  double sc_sign;
  int tc_axis;
  double tc_sign;
};
constexpr std::array<GlFace, kNumCubeFaces> kGlTable = {{
    {0, +1, 2, -1, 1, -1},  // +X: sc = -rz, tc = -ry
    {0, -1, 2, +1, 1, -1},  // -X: sc = +rz, tc = -ry
    {1, +1, 0, +1, 2, +1},  // +Y: sc = +rx, tc = +rz
    {1, -1, 0, +1, 2, -1},  // -Y: sc = +rx, tc = -rz
    {2, +1, 0, +1, 1, -1},  // +Z: sc = +rx, tc = -ry
    {2, -1, 0, -1, 1, -1},  // -Z: sc = -rx, tc = -ry
}};

TEST(CubeMapTest, RotationsAreProperAndAxisAligned) {
  for (CubeFace face : kCubeFaces) {
    const Eigen::Matrix3d r = CubeFaceRotation(face);
    EXPECT_EQ(r.transpose() * r, Eigen::Matrix3d::Identity()) << CubeFaceName(face);
    EXPECT_EQ(r.determinant(), 1.0) << CubeFaceName(face);
    for (int i = 0; i < 9; ++i) {
      const double v = r(i / 3, i % 3);
      EXPECT_TRUE(v == 0.0 || v == 1.0 || v == -1.0) << CubeFaceName(face);
    }
  }
}

TEST(CubeMapTest, FacesLookAlongTheirAxesInGlOrder) {
  const std::array<Eigen::Vector3d, kNumCubeFaces> axes = {
      Eigen::Vector3d::UnitX(),  -Eigen::Vector3d::UnitX(), Eigen::Vector3d::UnitY(),
      -Eigen::Vector3d::UnitY(), Eigen::Vector3d::UnitZ(),  -Eigen::Vector3d::UnitZ()};
  const std::vector<SplatProjection> projections = Projections(kSize);
  for (int f = 0; f < kNumCubeFaces; ++f) {
    EXPECT_EQ(CubeFaceRotation(kCubeFaces[f]) * axes[f], Eigen::Vector3d::UnitZ());
    // The axis lands on the face centre, u = v = size / 2: pixel (size / 2, size / 2).
    int x = -1, y = -1;
    float z = 0;
    ASSERT_TRUE(projections[f].Project(10.0f * axes[f].cast<float>(), &x, &y, &z));
    EXPECT_EQ(x, kSize / 2);
    EXPECT_EQ(y, kSize / 2);
    EXPECT_EQ(z, 10.0f);
    // ... and on no other face: the five others see it at 90 degrees or behind.
    for (int g = 0; g < kNumCubeFaces; ++g) {
      if (g != f) {
        EXPECT_FALSE(projections[g].Project(10.0f * axes[f].cast<float>(), &x, &y, &z));
      }
    }
  }
}

TEST(CubeMapTest, ImageRightAndDownFollowTheGlTable) {
  // The table of cube_map.h: image right and image down in the scan frame.
  const std::array<std::array<Eigen::Vector3d, 2>, kNumCubeFaces> right_down = {{
      {-Eigen::Vector3d::UnitZ(), Eigen::Vector3d::UnitY()},
      {Eigen::Vector3d::UnitZ(), Eigen::Vector3d::UnitY()},
      {Eigen::Vector3d::UnitX(), -Eigen::Vector3d::UnitZ()},
      {Eigen::Vector3d::UnitX(), Eigen::Vector3d::UnitZ()},
      {Eigen::Vector3d::UnitX(), Eigen::Vector3d::UnitY()},
      {-Eigen::Vector3d::UnitX(), Eigen::Vector3d::UnitY()},
  }};
  for (int f = 0; f < kNumCubeFaces; ++f) {
    const Eigen::Matrix3d r = CubeFaceRotation(kCubeFaces[f]);
    EXPECT_EQ(Eigen::Vector3d(r.row(0)), right_down[f][0]) << CubeFaceName(kCubeFaces[f]);
    EXPECT_EQ(Eigen::Vector3d(r.row(1)), right_down[f][1]) << CubeFaceName(kCubeFaces[f]);
  }
}

TEST(CubeMapTest, PixelsAreGlTextureCoordinatesWithTUp) {
  // For directions whose major axis picks face f, GL samples (s, t) = ((sc / |ma| + 1) / 2,
  // (tc / |ma| + 1) / 2); our pixel coordinates are u = s * size and v = (1 - t) * size.
  const std::vector<SplatProjection> projections = Projections(kSize);
  std::mt19937 random(5);
  std::normal_distribution<double> normal;
  int checked = 0;
  for (int i = 0; i < 2000; ++i) {
    const Eigen::Vector3d r(normal(random), normal(random), normal(random));
    int major = 0;
    r.cwiseAbs().maxCoeff(&major);
    const int f = 2 * major + (r[major] < 0 ? 1 : 0);
    const GlFace& gl = kGlTable[f];
    ASSERT_EQ(gl.major_axis, major);
    ASSERT_EQ(gl.major_sign, r[major] < 0 ? -1.0 : 1.0);
    const double ma = std::abs(r[major]);
    const double s = 0.5 * (gl.sc_sign * r[gl.sc_axis] / ma + 1.0);
    const double t = 0.5 * (gl.tc_sign * r[gl.tc_axis] / ma + 1.0);
    const Eigen::Vector3f p = (7.0 * r.normalized()).cast<float>();
    int x = -1, y = -1;
    float z = 0;
    ASSERT_TRUE(projections[f].Project(p, &x, &y, &z));
    // Away from pixel borders the pixel is certain despite float rounding.
    const double u = s * kSize, v = (1.0 - t) * kSize;
    if (std::abs(u - std::round(u)) < 1e-3 || std::abs(v - std::round(v)) < 1e-3) continue;
    EXPECT_EQ(x, std::min(static_cast<int>(u), kSize - 1)) << f;
    EXPECT_EQ(y, std::min(static_cast<int>(v), kSize - 1)) << f;
    ++checked;
  }
  EXPECT_GT(checked, 1900);
}

// Which faces a point lands on, as a bit set.
int LandingFaces(const std::vector<SplatProjection>& projections, const Eigen::Vector3f& p) {
  int faces = 0;
  for (int f = 0; f < kNumCubeFaces; ++f) {
    int x, y;
    float z;
    if (projections[f].Project(p, &x, &y, &z)) faces |= 1 << f;
  }
  return faces;
}

TEST(CubeMapTest, SixFacesCoverEverySphereDirection) {
  const std::vector<SplatProjection> projections = Projections(kSize);
  std::vector<Eigen::Vector3f> directions;
  std::mt19937 random(11);
  std::normal_distribution<float> normal;
  for (int i = 0; i < 20000; ++i) {
    directions.emplace_back(normal(random), normal(random), normal(random));
  }
  // Directions on the cube's edges and corners, where faces meet.
  for (float a : {-1.0f, 1.0f}) {
    for (float b : {-1.0f, 1.0f}) {
      for (float c : {-1.0f, -0.3f, 0.0f, 0.7f, 1.0f}) {
        directions.emplace_back(a, b, c);
        directions.emplace_back(a, c, b);
        directions.emplace_back(c, a, b);
      }
    }
  }
  for (const Eigen::Vector3f& d : directions) {
    const Eigen::Vector3f p = 10.0f * d;
    const int faces = LandingFaces(projections, p);
    int major = 0;
    p.cwiseAbs().maxCoeff(&major);
    const int dominant = 2 * major + (p[major] < 0 ? 1 : 0);
    EXPECT_TRUE(faces & (1 << dominant)) << p.transpose();
    // A second face only where two components tie in magnitude: an edge or a corner.
    const int count = __builtin_popcount(faces);
    const Eigen::Vector3f a = p.cwiseAbs();
    const int ties = (a[0] == a[1]) + (a[1] == a[2]) + (a[0] == a[2]);
    if (ties == 0) {
      EXPECT_EQ(count, 1) << p.transpose();
    }
    EXPECT_LE(count, 3);
  }
}

TEST(CubeMapTest, EdgesLandOnBothFacesAndCornersOnThree) {
  constexpr int kSmall = 8;
  const std::vector<SplatProjection> projections = Projections(kSmall);
  auto pixel = [&](CubeFace face, const Eigen::Vector3f& p) {
    int x = -1, y = -1;
    float z = 0;
    EXPECT_TRUE(projections[static_cast<int>(face)].Project(p, &x, &y, &z)) << CubeFaceName(face);
    return std::array<int, 2>{x, y};
  };
  // The corner (+X, +Y, +Z): the right or bottom border of each of its three faces.
  const Eigen::Vector3f corner(5, 5, 5);
  EXPECT_EQ(LandingFaces(projections, corner), 0b010101);
  EXPECT_EQ(pixel(CubeFace::kPositiveX, corner), (std::array<int, 2>{0, kSmall - 1}));
  EXPECT_EQ(pixel(CubeFace::kPositiveY, corner), (std::array<int, 2>{kSmall - 1, 0}));
  EXPECT_EQ(pixel(CubeFace::kPositiveZ, corner), (std::array<int, 2>{kSmall - 1, kSmall - 1}));
  // The edge between +X and +Y: u = 4 (-2 / 5) + 4 = 2.4 on the one, v = 2.4 on the other.
  const Eigen::Vector3f edge(5, 5, 2);
  EXPECT_EQ(LandingFaces(projections, edge), 0b000101);
  EXPECT_EQ(pixel(CubeFace::kPositiveX, edge), (std::array<int, 2>{2, kSmall - 1}));
  EXPECT_EQ(pixel(CubeFace::kPositiveY, edge), (std::array<int, 2>{kSmall - 1, 2}));
}

TEST(CubeMapTest, CameraHasA90DegreeFieldOfView) {
  const geom::Camera camera = CubeFaceCamera(3840);
  EXPECT_EQ(camera.model, geom::CameraModel::kPinhole);
  EXPECT_EQ(camera.width, 3840u);
  EXPECT_EQ(camera.height, 3840u);
  EXPECT_EQ(camera.params, (std::vector<double>{1920, 1920, 1920, 1920}));
  // The left border u = 0 is at 45 degrees from the axis.
  EXPECT_NEAR(camera.CamFromImg(Eigen::Vector2d(0, 1920)).x(), -1.0, 1e-15);
  EXPECT_THROW(CubeFaceCamera(0), std::invalid_argument);
}

TEST(CubeMapTest, ViewsAreCentredWhereAsked) {
  const Eigen::Vector3d centre(3, -2, 1.5);
  const std::vector<SplatView> views = CubeMapViews(kSize, centre);
  ASSERT_EQ(views.size(), static_cast<size_t>(kNumCubeFaces));
  const std::vector<SplatProjection> projections = Projections(kSize, centre);
  for (int f = 0; f < kNumCubeFaces; ++f) {
    EXPECT_LT((views[f].cam_from_scan.Origin() - centre).norm(), 1e-12);
    const Eigen::Vector3d axis = CubeFaceRotation(kCubeFaces[f]).row(2).transpose();
    int x, y;
    float z;
    ASSERT_TRUE(projections[f].Project((centre + 4.0 * axis).cast<float>(), &x, &y, &z));
    EXPECT_EQ(x, kSize / 2);
    EXPECT_EQ(y, kSize / 2);
    EXPECT_FLOAT_EQ(z, 4.0f);
  }
}

TEST(CubeMapTest, FaceNames) {
  std::vector<std::string_view> names;
  for (CubeFace face : kCubeFaces) names.push_back(CubeFaceName(face));
  EXPECT_EQ(names, (std::vector<std::string_view>{"px", "nx", "py", "ny", "pz", "nz"}));
}

}  // namespace
}  // namespace scanmerge::render
