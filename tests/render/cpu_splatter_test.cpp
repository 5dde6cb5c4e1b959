#include "render/cpu_splatter.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <numbers>
#include <numeric>
#include <random>
#include <stdexcept>
#include <vector>

#include <gtest/gtest.h>
#include <Eigen/Geometry>

#include "geom/camera.h"
#include "geom/rigid3.h"
#include "render/cube_map.h"
#include "render/splat.h"
#include "tests/render/splat_test_scenes.h"

namespace scanmerge::render {
namespace {

using splat_test::Cloud;
using splat_test::ExpectSame;
using splat_test::kInf;
using splat_test::PinholeView;
using splat_test::Reference;

// About n points of the mixed scan.
Cloud MixedScan(int64_t n, uint32_t seed) {
  return splat_test::MixedScan(static_cast<int>(std::sqrt(static_cast<double>(n))), seed);
}

std::vector<SplatView> MixedViews() { return splat_test::MixedViews(96); }

std::vector<SplatOutput> RenderInChunks(const Cloud& cloud, std::span<const SplatView> views,
                                        int threads, size_t chunk, bool reverse_chunks) {
  CpuSplatter splatter(SplatOptions{.threads = threads});
  std::vector<SplatOutput> outputs;
  splatter.Begin(views, &outputs);
  std::vector<size_t> starts;
  for (size_t begin = 0; begin < cloud.points.size(); begin += chunk) starts.push_back(begin);
  if (reverse_chunks) std::reverse(starts.begin(), starts.end());
  for (size_t begin : starts) {
    const size_t n = std::min(chunk, cloud.points.size() - begin);
    splatter.Add(std::span(cloud.points).subspan(begin, n),
                 std::span(cloud.colors).subspan(begin, n), static_cast<int64_t>(begin));
  }
  splatter.Finish();
  return outputs;
}

TEST(CpuSplatterTest, ConstantColourPlaneHasItsColourAndDepthEverywhere) {
  // A plane 5 m in front of a 40 x 30 camera, sampled four times per pixel.
  const SplatView view = PinholeView(40, 30, 25.0);
  Cloud plane;
  for (int y = 0; y < 60; ++y) {
    for (int x = 0; x < 80; ++x) {
      const double u = (x + 0.5) / 2.0, v = (y + 0.5) / 2.0;
      plane.Add(
          Eigen::Vector3d((u - 20.0) / 25.0 * 5.0, (v - 15.0) / 25.0 * 5.0, 5.0).cast<float>(),
          geom::Rgb8{10, 200, 30});
    }
  }
  CpuSplatter splatter;
  std::vector<SplatOutput> outputs;
  const SplatSummary summary = splatter.Render(plane.points, plane.colors, {&view, 1}, &outputs);
  EXPECT_EQ(summary.points, 4800);
  EXPECT_EQ(summary.landed, 4800);
  EXPECT_EQ(summary.covered, 1200);
  const SplatOutput& out = outputs[0];
  const SplatProjection projection = SplatProjection::FromView(view, SplatOptions().near_z);
  for (int y = 0; y < 30; ++y) {
    for (int x = 0; x < 40; ++x) {
      EXPECT_EQ(out.mask(x, y), 1);
      EXPECT_EQ(out.rgb(x, y), (geom::Rgb8{10, 200, 30}));
      EXPECT_EQ(out.depth(x, y), 5.0f);
      // All four samples tie at z = 5: the first of them in index order wins.
      const int32_t i = out.index(x, y);
      ASSERT_GE(i, 0);
      EXPECT_EQ(i, (2 * y) * 80 + 2 * x);
      int px, py;
      float z;
      ASSERT_TRUE(projection.Project(plane.points[i], &px, &py, &z));
      EXPECT_EQ(px, x);
      EXPECT_EQ(py, y);
    }
  }
}

TEST(CpuSplatterTest, TiltedPlaneHasItsZDepth) {
  // The camera 3 m above the plane z = 0 of the scan, looking down it at 30 degrees from vertical:
  // each pixel's depth is the z of its viewing ray's hit, 3 / (ray . down) along the axis.
  const double tilt = std::numbers::pi / 6;
  const Eigen::Matrix3d scan_from_cam =
      Eigen::AngleAxisd(tilt, Eigen::Vector3d::UnitX()).toRotationMatrix() *
      Eigen::Vector3d(1, -1, -1).asDiagonal();
  const Eigen::Vector3d centre(0.2, -0.4, 3.0);
  const geom::Rigid3 scan_from_cam_pose(Eigen::Quaterniond(scan_from_cam), centre);
  const SplatView view = PinholeView(64, 48, 40.0, scan_from_cam_pose.Inverse());
  Cloud plane;
  for (int y = -300; y < 300; ++y) {
    for (int x = -300; x < 300; ++x)
      plane.Add(Eigen::Vector3f(0.02f * x, 0.02f * y, 0), {50, 60, 70});
  }
  CpuSplatter splatter;
  std::vector<SplatOutput> outputs;
  splatter.Render(plane.points, plane.colors, {&view, 1}, &outputs);
  const geom::Camera& camera = view.camera;
  int checked = 0;
  for (int y = 0; y < 48; ++y) {
    for (int x = 0; x < 64; ++x) {
      ASSERT_EQ(outputs[0].mask(x, y), 1) << x << " " << y;
      // The winning point lies on the plane, within the pixel: its depth is the ray's depth at
      // the pixel up to the pixel's footprint.
      const Eigen::Vector3d ray =
          camera.CamFromImg(Eigen::Vector2d(x + 0.5, y + 0.5)).homogeneous();
      const Eigen::Vector3d ray_in_scan = scan_from_cam * ray;
      const double z = -centre.z() / ray_in_scan.z();
      EXPECT_NEAR(outputs[0].depth(x, y), z, 0.05 * z) << x << " " << y;
      const Eigen::Vector3d point = plane.points[outputs[0].index(x, y)].cast<double>();
      EXPECT_NEAR(outputs[0].depth(x, y), (view.cam_from_scan * point).z(), 1e-5);
      ++checked;
    }
  }
  EXPECT_EQ(checked, 64 * 48);
}

TEST(CpuSplatterTest, PointOnCubeCornerLandsOnItsThreeFaces) {
  const std::vector<SplatView> views = CubeMapViews(8);
  Cloud cloud;
  cloud.Add(Eigen::Vector3f(-4, 4, -4), geom::Rgb8{1, 2, 3});  // the -X, +Y, -Z corner
  CpuSplatter splatter;
  std::vector<SplatOutput> outputs;
  const SplatSummary summary = splatter.Render(cloud.points, cloud.colors, views, &outputs);
  EXPECT_EQ(summary.landed, 3);
  EXPECT_EQ(summary.covered, 3);
  // -X: right +Z (u = 0), down +Y (v = 8); +Y: right +X (u = 0), down -Z (v = 8); -Z: right -X
  // (u = 8), down +Y (v = 8).
  const std::array<std::array<int, 3>, 3> expected = {{{1, 0, 7}, {2, 0, 7}, {5, 7, 7}}};
  for (const auto& [face, x, y] : expected) {
    EXPECT_EQ(outputs[face].index(x, y), 0) << face;
    EXPECT_EQ(outputs[face].depth(x, y), 4.0f) << face;
    EXPECT_EQ(outputs[face].rgb(x, y), (geom::Rgb8{1, 2, 3}));
  }
  int real = 0;
  for (const SplatOutput& out : outputs)
    real += std::count(out.mask.pixels.begin(), out.mask.pixels.end(), 1);
  EXPECT_EQ(real, 3);
}

TEST(CpuSplatterTest, PointsBehindOrAtTheNearPlaneAreDropped) {
  const SplatView view = PinholeView(16, 16, 8.0);
  Cloud cloud;
  cloud.Add(Eigen::Vector3f(0, 0, -5), {1, 1, 1});     // behind, would project to the centre
  cloud.Add(Eigen::Vector3f(1, 1, -5), {1, 1, 1});     // behind, mirrored into the image
  cloud.Add(Eigen::Vector3f(0, 0, 0), {1, 1, 1});      // at the centre of projection
  cloud.Add(Eigen::Vector3f(0, 0, 1e-3f), {1, 1, 1});  // at near_z exactly: z <= near_z
  cloud.Add(Eigen::Vector3f(0, 0, 2e-3f), {9, 9, 9});  // just beyond: lands
  cloud.Add(Eigen::Vector3f(0, 0, 1e-3f), {1, 1, 1});
  CpuSplatter splatter;
  std::vector<SplatOutput> outputs;
  const SplatSummary summary = splatter.Render(cloud.points, cloud.colors, {&view, 1}, &outputs);
  EXPECT_EQ(summary.landed, 1);
  EXPECT_EQ(summary.covered, 1);
  EXPECT_EQ(outputs[0].index(8, 8), 4);
  EXPECT_EQ(outputs[0].rgb(8, 8), (geom::Rgb8{9, 9, 9}));

  // A larger near_z drops that point too.
  CpuSplatter far_splatter(SplatOptions{.near_z = 0.01f});
  EXPECT_EQ(far_splatter.Render(cloud.points, cloud.colors, {&view, 1}, &outputs).landed, 0);
  EXPECT_EQ(outputs[0].index(8, 8), -1);
  EXPECT_EQ(outputs[0].depth(8, 8), kInf);
}

TEST(CpuSplatterTest, NearestPointWins) {
  const SplatView view = PinholeView(8, 8, 4.0);
  Cloud cloud;
  cloud.Add(Eigen::Vector3f(0, 0, 3), {1, 0, 0});
  cloud.Add(Eigen::Vector3f(0, 0, 2), {0, 1, 0});  // nearer, later: wins
  cloud.Add(Eigen::Vector3f(0, 0, 2.5f), {0, 0, 1});
  CpuSplatter splatter;
  std::vector<SplatOutput> outputs;
  const SplatSummary summary = splatter.Render(cloud.points, cloud.colors, {&view, 1}, &outputs);
  EXPECT_EQ(summary.landed, 3);
  EXPECT_EQ(summary.covered, 1);
  EXPECT_EQ(outputs[0].index(4, 4), 1);
  EXPECT_EQ(outputs[0].depth(4, 4), 2.0f);
  EXPECT_EQ(outputs[0].rgb(4, 4), (geom::Rgb8{0, 1, 0}));
}

TEST(CpuSplatterTest, EqualDepthGoesToTheLowerIndexWhateverTheOrder) {
  const SplatView view = PinholeView(8, 8, 4.0);
  const std::vector<Eigen::Vector3f> point = {Eigen::Vector3f(0.1f, 0, 2)};
  const std::vector<Eigen::Vector3f> twin = {Eigen::Vector3f(0.12f, 0, 2)};  // same pixel, same z
  const std::vector<geom::Rgb8> red = {{255, 0, 0}}, blue = {{0, 0, 255}};
  for (bool lower_first : {true, false}) {
    CpuSplatter splatter;
    std::vector<SplatOutput> outputs;
    splatter.Begin({&view, 1}, &outputs);
    if (lower_first) {
      splatter.Add(point, red, 5);
      splatter.Add(twin, blue, 9);
    } else {
      splatter.Add(twin, blue, 9);
      splatter.Add(point, red, 5);
    }
    splatter.Finish();
    EXPECT_EQ(outputs[0].index(4, 4), 5);
    EXPECT_EQ(outputs[0].rgb(4, 4), (geom::Rgb8{255, 0, 0}));
  }
  // Within one chunk, too.
  Cloud cloud;
  cloud.Add(twin[0], blue[0]);
  cloud.Add(point[0], red[0]);
  CpuSplatter splatter;
  std::vector<SplatOutput> outputs;
  splatter.Render(cloud.points, cloud.colors, {&view, 1}, &outputs);
  EXPECT_EQ(outputs[0].index(4, 4), 0);
  EXPECT_EQ(outputs[0].rgb(4, 4), (geom::Rgb8{0, 0, 255}));
}

TEST(CpuSplatterTest, MatchesTheRuleBitForBit) {
  const Cloud cloud = MixedScan(60000, 1);
  const std::vector<SplatView> views = MixedViews();
  const std::vector<SplatOutput> expected = Reference(cloud, views);
  CpuSplatter splatter;
  std::vector<SplatOutput> outputs;
  const SplatSummary summary = splatter.Render(cloud.points, cloud.colors, views, &outputs);
  ExpectSame(outputs, expected);
  int64_t covered = 0;
  for (const SplatOutput& out : expected)
    covered += std::count(out.mask.pixels.begin(), out.mask.pixels.end(), 1);
  EXPECT_EQ(summary.covered, covered);
  EXPECT_EQ(summary.points, static_cast<int64_t>(cloud.points.size()));
  EXPECT_GT(summary.landed, summary.covered);
}

TEST(CpuSplatterTest, ChunkedEqualsOneShotInAnyChunkOrder) {
  const Cloud cloud = MixedScan(40000, 2);
  const std::vector<SplatView> views = MixedViews();
  const std::vector<SplatOutput> one_shot =
      RenderInChunks(cloud, views, 2, cloud.points.size(), false);
  ExpectSame(RenderInChunks(cloud, views, 2, 7919, false), one_shot);
  ExpectSame(RenderInChunks(cloud, views, 2, 1000, true), one_shot);
  ExpectSame(RenderInChunks(cloud, views, 2, 1, false), RenderInChunks(cloud, views, 1, 1, true));
}

TEST(CpuSplatterTest, SameImagesAtAnyThreadCount) {
  const Cloud cloud = MixedScan(50000, 3);
  const std::vector<SplatView> views = MixedViews();
  const std::vector<SplatOutput> one = RenderInChunks(cloud, views, 1, cloud.points.size(), false);
  ExpectSame(RenderInChunks(cloud, views, 2, cloud.points.size(), false), one);
  ExpectSame(RenderInChunks(cloud, views, 3, cloud.points.size(), false), one);
  ExpectSame(RenderInChunks(cloud, views, 7, 12345, false), one);
}

TEST(CpuSplatterTest, ManyViewsSplitAChunkIntoSubChunks) {
  // Points at random make a run per point and view they land in, here about two of these 16 views
  // of 53 degrees: 5M runs from 2.5M points, over twice the 2^21 a sub-chunk may have. The chunk
  // takes three, and tiles filled by one are read back by the next.
  std::vector<SplatView> views;
  for (int i = 0; i < 16; ++i) {
    const Eigen::Quaterniond turn(
        Eigen::AngleAxisd(2.0 * std::numbers::pi * i / 16, Eigen::Vector3d::UnitY()));
    views.push_back(PinholeView(8, 8, 8.0, geom::Rigid3(turn, Eigen::Vector3d::Zero())));
  }
  constexpr int kPoints = 2'500'000;
  std::vector<int> order(kPoints);
  std::iota(order.begin(), order.end(), 0);
  std::mt19937 random(4);
  std::shuffle(order.begin(), order.end(), random);
  std::uniform_real_distribution<float> uniform(-1.0f, 1.0f);
  Cloud cloud;
  for (int i : order) {
    const float angle = 2.0f * std::numbers::pi_v<float> * (i % 1000) / 1000.0f;
    cloud.Add(Eigen::Vector3f(5 * std::sin(angle), 0.3f * uniform(random), 5 * std::cos(angle)) *
                  (1.0f + 0.1f * uniform(random)),
              geom::Rgb8{static_cast<uint8_t>(i), static_cast<uint8_t>(i >> 8), 0});
  }
  CpuSplatter splatter(SplatOptions{.threads = 2});
  std::vector<SplatOutput> outputs;
  const SplatSummary summary = splatter.Render(cloud.points, cloud.colors, views, &outputs);
  EXPECT_GT(summary.landed, int64_t{1} << 22);
  ExpectSame(outputs, Reference(cloud, views));
}

TEST(CpuSplatterTest, ReusedOutputsKeepNothingOfTheLastFrame) {
  const std::vector<SplatView> views = MixedViews();
  const Cloud dense = MixedScan(40000, 5);
  Cloud sparse;
  sparse.Add(Eigen::Vector3f(0, 0, 7), {4, 4, 4});
  sparse.Add(Eigen::Vector3f(8, 1, 1), {5, 5, 5});
  CpuSplatter splatter;
  std::vector<SplatOutput> outputs;
  splatter.Render(dense.points, dense.colors, views, &outputs);
  const SplatSummary summary = splatter.Render(sparse.points, sparse.colors, views, &outputs);
  ExpectSame(outputs, Reference(sparse, views));
  EXPECT_EQ(summary.points, 2);
  // A new frame of other sizes gets images of its own sizes.
  const std::vector<SplatView> small = CubeMapViews(4);
  splatter.Render(sparse.points, sparse.colors, small, &outputs);
  ExpectSame(outputs, Reference(sparse, small));
}

TEST(CpuSplatterTest, NoPointsGiveEmptyImages) {
  const std::vector<SplatView> views = CubeMapViews(70);
  CpuSplatter splatter;
  std::vector<SplatOutput> outputs;
  const SplatSummary summary = splatter.Render({}, {}, views, &outputs);
  EXPECT_EQ(summary.covered, 0);
  ExpectSame(outputs, Reference(Cloud(), views));
}

TEST(CpuSplatterTest, RejectsBadInput) {
  EXPECT_THROW(CpuSplatter(SplatOptions{.near_z = 0.0f}), std::invalid_argument);
  EXPECT_THROW(CpuSplatter(SplatOptions{.near_z = std::numeric_limits<float>::quiet_NaN()}),
               std::invalid_argument);
  EXPECT_THROW(CpuSplatter(SplatOptions{.near_z = kInf}), std::invalid_argument);
  EXPECT_THROW(CpuSplatter(SplatOptions{.threads = -1}), std::invalid_argument);

  CpuSplatter splatter;
  std::vector<SplatOutput> outputs;
  const std::vector<Eigen::Vector3f> points = {{0, 0, 1}, {0, 0, 2}};
  const std::vector<geom::Rgb8> colors = {{1, 1, 1}, {2, 2, 2}};
  EXPECT_THROW(splatter.Add(points, colors, 0), std::logic_error);
  EXPECT_THROW(splatter.Finish(), std::logic_error);

  SplatView distorted = PinholeView(8, 8, 4.0);
  distorted.camera.model = geom::CameraModel::kSimpleRadial;
  distorted.camera.params = {4.0, 4.0, 4.0, 0.0};
  EXPECT_THROW(splatter.Begin({&distorted, 1}, &outputs), std::invalid_argument);
  SplatView bad_focal = PinholeView(8, 8, -4.0);
  EXPECT_THROW(splatter.Begin({&bad_focal, 1}, &outputs), std::invalid_argument);
  SplatView empty_camera = PinholeView(0, 8, 4.0);
  EXPECT_THROW(splatter.Begin({&empty_camera, 1}, &outputs), std::invalid_argument);
  SplatView nan_pose = PinholeView(8, 8, 4.0);
  nan_pose.cam_from_scan.translation.x() = std::numeric_limits<double>::quiet_NaN();
  EXPECT_THROW(splatter.Begin({&nan_pose, 1}, &outputs), std::invalid_argument);
  const SplatView good = PinholeView(8, 8, 4.0);
  EXPECT_THROW(splatter.Begin({&good, 1}, nullptr), std::invalid_argument);

  splatter.Begin({&good, 1}, &outputs);
  EXPECT_THROW(splatter.Add(points, std::span(colors).first(1), 0), std::invalid_argument);
  EXPECT_THROW(splatter.Add(points, colors, -1), std::invalid_argument);
  EXPECT_THROW(splatter.Add(points, colors, std::numeric_limits<int32_t>::max()),
               std::invalid_argument);
  splatter.Add(points, colors, std::numeric_limits<int32_t>::max() - 1);  // the last two indices
  splatter.Finish();
  EXPECT_EQ(outputs[0].index(4, 4), std::numeric_limits<int32_t>::max() - 1);
}

}  // namespace
}  // namespace scanmerge::render
