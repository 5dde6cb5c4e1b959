#include "render/gl_splatter.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <limits>
#include <memory>
#include <ostream>
#include <random>
#include <stdexcept>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <Eigen/Geometry>

#include "geom/camera.h"
#include "geom/rigid3.h"
#include "render/cube_map.h"
#include "render/gl_context.h"
#include "render/splat.h"
#include "render/splatter_factory.h"
#include "tests/render/splat_test_scenes.h"

namespace scanmerge::render {

// Test names and failure messages show the context by name.
void PrintTo(GlContext context, std::ostream* os) {
  *os << (context == GlContext::kOsMesa ? "OSMesa" : "EGL");
}

namespace {

using splat_test::Cloud;
using splat_test::Covered;
using splat_test::ExpectSame;
using splat_test::kInf;
using splat_test::PinholeView;
using splat_test::Reference;

// The shared mixed scan, and every 7th point again further on with another colour: equal z on one
// pixel, for the tie rule.
Cloud MixedScan(int rings, uint32_t seed) {
  Cloud cloud = splat_test::MixedScan(rings, seed);
  const size_t n = cloud.points.size();
  for (size_t i = 0; i < n; i += 7) {
    cloud.Add(cloud.points[i], geom::Rgb8{250, static_cast<uint8_t>(i), 250});
  }
  return cloud;
}

std::vector<SplatView> MixedViews() { return splat_test::MixedViews(64); }

std::string ContextName(GlContext context) {
  return context == GlContext::kOsMesa ? "OsMesa" : "Egl";
}

// Every test runs on both contexts. A context that cannot be made here skips, saying why; once one
// is made, any failure of the splatter is a test failure.
class GlSplatterTest : public ::testing::TestWithParam<GlContext> {
 protected:
  void SetUp() override {
    try {
      GetParam() == GlContext::kOsMesa ? internal::CreateOsMesaGl() : internal::CreateEglGl();
    } catch (const std::runtime_error& error) {
      GTEST_SKIP() << "no " << ContextName(GetParam()) << " context here: " << error.what();
    }
  }

  std::unique_ptr<GlSplatter> Make(const SplatOptions& options = {},
                                   const GlSplatterOptions& gl_options = {}) {
    return std::make_unique<GlSplatter>(GetParam(), options, gl_options);
  }

  // Cloud points [begin, begin + n) as one Add.
  static void AddRange(GlSplatter* splatter, const Cloud& cloud, size_t begin, size_t n) {
    splatter->Add(std::span(cloud.points).subspan(begin, n),
                  std::span(cloud.colors).subspan(begin, n), static_cast<int64_t>(begin));
  }
};

TEST_P(GlSplatterTest, ReportsItsRenderer) {
  const std::unique_ptr<GlSplatter> splatter = Make();
  EXPECT_FALSE(splatter->renderer().empty());
  std::printf("renderer: %s\n", splatter->renderer().c_str());
}

TEST_P(GlSplatterTest, ConstantColourPlaneHasItsColourAndDepthEverywhere) {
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
  const std::unique_ptr<GlSplatter> splatter = Make();
  std::vector<SplatOutput> outputs;
  const SplatSummary summary = splatter->Render(plane.points, plane.colors, {&view, 1}, &outputs);
  EXPECT_EQ(summary.points, 4800);
  EXPECT_EQ(summary.landed, 4800);
  EXPECT_EQ(summary.covered, 1200);
  const SplatOutput& out = outputs[0];
  ASSERT_EQ(out.rgb.width, 40);
  ASSERT_EQ(out.rgb.height, 30);
  for (int y = 0; y < 30; ++y) {
    for (int x = 0; x < 40; ++x) {
      EXPECT_EQ(out.mask(x, y), 1);
      EXPECT_EQ(out.rgb(x, y), (geom::Rgb8{10, 200, 30}));
      EXPECT_EQ(out.depth(x, y), 5.0f);
      // All four samples tie at z = 5: the first in index order wins. Row y of the image is the
      // plane's row y (GL's bottom-left origin does not flip it).
      EXPECT_EQ(out.index(x, y), (2 * y) * 80 + 2 * x) << x << " " << y;
    }
  }
}

TEST_P(GlSplatterTest, PointOnTheAxisLandsOnTheFaceCentre) {
  const std::vector<SplatView> views = CubeMapViews(8);
  Cloud cloud;
  cloud.Add(Eigen::Vector3f(5, 0, 0), geom::Rgb8{1, 0, 0});   // +X
  cloud.Add(Eigen::Vector3f(0, 0, -6), geom::Rgb8{0, 0, 1});  // -Z
  const std::unique_ptr<GlSplatter> splatter = Make();
  std::vector<SplatOutput> outputs;
  const SplatSummary summary = splatter->Render(cloud.points, cloud.colors, views, &outputs);
  EXPECT_EQ(summary.landed, 2);
  EXPECT_EQ(summary.covered, 2);
  // u = v = 4 exactly: pixel (4, 4).
  EXPECT_EQ(outputs[0].index(4, 4), 0);
  EXPECT_EQ(outputs[0].depth(4, 4), 5.0f);
  EXPECT_EQ(outputs[0].rgb(4, 4), (geom::Rgb8{1, 0, 0}));
  EXPECT_EQ(outputs[5].index(4, 4), 1);
  EXPECT_EQ(outputs[5].depth(4, 4), 6.0f);
}

TEST_P(GlSplatterTest, PointOnCubeCornerLandsOnItsThreeFaces) {
  const std::vector<SplatView> views = CubeMapViews(8);
  Cloud cloud;
  cloud.Add(Eigen::Vector3f(-4, 4, -4), geom::Rgb8{1, 2, 3});  // the -X, +Y, -Z corner
  cloud.Add(Eigen::Vector3f(2, 0, 2), geom::Rgb8{4, 5, 6});    // the +X, +Z edge
  const std::unique_ptr<GlSplatter> splatter = Make();
  std::vector<SplatOutput> outputs;
  const SplatSummary summary = splatter->Render(cloud.points, cloud.colors, views, &outputs);
  EXPECT_EQ(summary.landed, 5);
  EXPECT_EQ(summary.covered, 5);
  // -X: right +Z (u = 0), down +Y (v = 8); +Y: right +X (u = 0), down -Z (v = 8); -Z: right -X
  // (u = 8), down +Y (v = 8).
  const std::array<std::array<int, 3>, 3> corner = {{{1, 0, 7}, {2, 0, 7}, {5, 7, 7}}};
  for (const auto& [face, x, y] : corner) {
    EXPECT_EQ(outputs[face].index(x, y), 0) << face;
    EXPECT_EQ(outputs[face].depth(x, y), 4.0f) << face;
    EXPECT_EQ(outputs[face].rgb(x, y), (geom::Rgb8{1, 2, 3})) << face;
  }
  // +X: right -Z (u = 0 at z = 2), down +Y (v = 4); +Z: right +X (u = 8), down +Y (v = 4).
  EXPECT_EQ(outputs[0].index(0, 4), 1);
  EXPECT_EQ(outputs[4].index(7, 4), 1);
  EXPECT_EQ(outputs[4].depth(7, 4), 2.0f);
  EXPECT_EQ(Covered(outputs), 5);
}

TEST_P(GlSplatterTest, PointsBehindAtOrBeyondTheBordersAreDropped) {
  const SplatView view = PinholeView(16, 16, 8.0);
  Cloud cloud;
  cloud.Add(Eigen::Vector3f(0, 0, -5), {1, 1, 1});           // behind, would project to the centre
  cloud.Add(Eigen::Vector3f(1, 1, -5), {1, 1, 1});           // behind, mirrored into the image
  cloud.Add(Eigen::Vector3f(0, 0, 0), {1, 1, 1});            // at the centre of projection
  cloud.Add(Eigen::Vector3f(0, 0, 1e-3f), {1, 1, 1});        // at near_z exactly: z <= near_z
  cloud.Add(Eigen::Vector3f(0, 0, 2e-3f), {9, 9, 9});        // just beyond: lands at (8, 8)
  cloud.Add(Eigen::Vector3f(1, 1, 1), {8, 8, 8});            // u = v = 16: the last column and row
  cloud.Add(Eigen::Vector3f(1.001f, 0, 1), {1, 1, 1});       // u just past the right border
  cloud.Add(Eigen::Vector3f(-1, -1, 1), {7, 7, 7});          // u = v = 0: the first column and row
  cloud.Add(Eigen::Vector3f(0.5e30f, 0, 1e30f), {6, 6, 6});  // far, but below 2^116: (12, 8)
  const float nan = std::numeric_limits<float>::quiet_NaN();
  cloud.Add(Eigen::Vector3f(nan, 0, 1), {1, 1, 1});
  cloud.Add(Eigen::Vector3f(0, kInf, 1), {1, 1, 1});
  cloud.Add(Eigen::Vector3f(0, 0, kInf), {1, 1, 1});
  const std::unique_ptr<GlSplatter> splatter = Make();
  std::vector<SplatOutput> outputs;
  const SplatSummary summary = splatter->Render(cloud.points, cloud.colors, {&view, 1}, &outputs);
  EXPECT_EQ(summary.landed, 4);
  EXPECT_EQ(summary.covered, 4);
  const SplatOutput& out = outputs[0];
  EXPECT_EQ(out.index(8, 8), 4);
  EXPECT_EQ(out.rgb(8, 8), (geom::Rgb8{9, 9, 9}));
  EXPECT_EQ(out.depth(8, 8), 2e-3f);
  EXPECT_EQ(out.index(15, 15), 5);
  EXPECT_EQ(out.index(0, 0), 7);
  EXPECT_EQ(out.index(12, 8), 8);
  EXPECT_EQ(out.depth(12, 8), 1e30f);
  EXPECT_EQ(out.index(1, 1), -1);
  EXPECT_EQ(out.depth(1, 1), kInf);
  EXPECT_EQ(out.mask(1, 1), 0);
  EXPECT_EQ(out.rgb(1, 1), (geom::Rgb8{0, 0, 0}));

  // A larger near_z drops the near point too.
  GlSplatter far_splatter(GetParam(), SplatOptions{.near_z = 0.01f});
  EXPECT_EQ(far_splatter.Render(cloud.points, cloud.colors, {&view, 1}, &outputs).landed, 3);
  EXPECT_EQ(outputs[0].index(8, 8), -1);
  EXPECT_EQ(outputs[0].depth(8, 8), kInf);
}

TEST_P(GlSplatterTest, EqualDepthGoesToTheLowerIndexWhateverTheOrder) {
  const SplatView view = PinholeView(8, 8, 4.0);
  // Five points on pixel (4, 4): indices 3 and 5 tie nearest, 1 is further, 0 and 7 tie further.
  Cloud cloud;
  const std::vector<std::pair<int, float>> points = {
      {0, 3.0f}, {1, 2.5f}, {3, 2.0f}, {5, 2.0f}, {7, 3.0f}};
  for (int i = 0; i < 8; ++i) cloud.Add(Eigen::Vector3f(-10, 0, 1), {0, 0, 0});  // off the image
  for (const auto& [i, z] : points) {
    cloud.points[i] = Eigen::Vector3f(0.02f * i * z, 0, z);  // u = 4 + 0.08 i: pixel (4, 4)
    cloud.colors[i] = geom::Rgb8{static_cast<uint8_t>(10 * i), 1, 2};
  }
  const std::vector<std::vector<int>> orders = {
      {0, 1, 2, 3, 4, 5, 6, 7}, {7, 6, 5, 4, 3, 2, 1, 0}, {5, 0, 7, 3, 1, 6, 2, 4}};
  for (const std::vector<int>& order : orders) {
    const std::unique_ptr<GlSplatter> splatter = Make();
    std::vector<SplatOutput> outputs;
    splatter->Begin({&view, 1}, &outputs);
    for (int i : order) AddRange(splatter.get(), cloud, i, 1);
    EXPECT_EQ(splatter->Finish().landed, 5);
    EXPECT_EQ(outputs[0].index(4, 4), 3) << ::testing::PrintToString(order);
    EXPECT_EQ(outputs[0].rgb(4, 4), (geom::Rgb8{30, 1, 2}));
    EXPECT_EQ(outputs[0].depth(4, 4), 2.0f);
  }
  // Without the nearer pair, 0 and 7 tie: 0 wins from either side.
  for (const std::vector<int>& order : {std::vector<int>{7, 0}, std::vector<int>{0, 7}}) {
    const std::unique_ptr<GlSplatter> splatter = Make();
    std::vector<SplatOutput> outputs;
    splatter->Begin({&view, 1}, &outputs);
    for (int i : order) AddRange(splatter.get(), cloud, i, 1);
    splatter->Finish();
    EXPECT_EQ(outputs[0].index(4, 4), 0);
  }
}

TEST_P(GlSplatterTest, MatchesTheRuleBitForBit) {
  const Cloud cloud = MixedScan(220, 1);
  const std::vector<SplatView> views = MixedViews();
  int64_t landed = 0;
  const std::vector<SplatOutput> expected = Reference(cloud, views, &landed);
  const std::unique_ptr<GlSplatter> splatter = Make();
  std::vector<SplatOutput> outputs;
  const SplatSummary summary = splatter->Render(cloud.points, cloud.colors, views, &outputs);
  ExpectSame(outputs, expected);
  EXPECT_EQ(summary.points, static_cast<int64_t>(cloud.points.size()));
  EXPECT_EQ(summary.landed, landed);
  EXPECT_EQ(summary.covered, Covered(expected));
}

TEST_P(GlSplatterTest, ChunkedAddEqualsOneAddInAnyChunkOrder) {
  const Cloud cloud = MixedScan(200, 2);
  const std::vector<SplatView> views = MixedViews();
  int64_t landed = 0;
  const std::vector<SplatOutput> expected = Reference(cloud, views, &landed);
  const size_t n = cloud.points.size();
  for (const size_t chunk : {size_t{7919}, size_t{3000}}) {
    std::vector<size_t> starts;
    for (size_t begin = 0; begin < n; begin += chunk) starts.push_back(begin);
    std::vector<std::vector<size_t>> orders = {starts, starts, starts};
    std::reverse(orders[1].begin(), orders[1].end());
    std::shuffle(orders[2].begin(), orders[2].end(), std::mt19937(static_cast<uint32_t>(chunk)));
    for (const std::vector<size_t>& order : orders) {
      const std::unique_ptr<GlSplatter> splatter = Make();
      std::vector<SplatOutput> outputs;
      splatter->Begin(views, &outputs);
      for (size_t begin : order) AddRange(splatter.get(), cloud, begin, std::min(chunk, n - begin));
      const SplatSummary summary = splatter->Finish();
      ExpectSame(outputs, expected);
      EXPECT_EQ(summary.landed, landed);
      EXPECT_EQ(summary.points, static_cast<int64_t>(n));
    }
  }
}

TEST_P(GlSplatterTest, OneAddOfMoreThanAnUploadChunk) {
  // 2^20 + 1000 points, uploaded in two chunks: ties at the seam go to the lower index.
  const SplatView view = PinholeView(32, 32, 16.0);
  Cloud cloud;
  const int n = (1 << 20) + 1000;
  for (int i = 0; i < n; ++i) {
    const int pixel = i % 1024;
    const float z = 1.0f + static_cast<float>((i / 1024) % 3);  // ties every 3 rounds
    cloud.Add(
        Eigen::Vector3f((pixel % 32 + 0.5f - 16) / 16 * z, (pixel / 32 + 0.5f - 16) / 16 * z, z),
        geom::Rgb8{static_cast<uint8_t>(i), static_cast<uint8_t>(i >> 8),
                   static_cast<uint8_t>(i >> 16)});
  }
  int64_t landed = 0;
  const std::vector<SplatOutput> expected = Reference(cloud, {&view, 1}, &landed);
  const std::unique_ptr<GlSplatter> splatter = Make();
  std::vector<SplatOutput> outputs;
  const SplatSummary summary = splatter->Render(cloud.points, cloud.colors, {&view, 1}, &outputs);
  ExpectSame(outputs, expected);
  EXPECT_EQ(summary.landed, landed);
  EXPECT_EQ(summary.landed, n);
}

TEST_P(GlSplatterTest, SmallTilesGiveTheSameImages) {
  const Cloud cloud = MixedScan(150, 3);
  const std::vector<SplatView> views = MixedViews();
  int64_t landed = 0;
  const std::vector<SplatOutput> expected = Reference(cloud, views, &landed);
  const std::unique_ptr<GlSplatter> splatter = Make({}, GlSplatterOptions{.max_tile_size = 23});
  std::vector<SplatOutput> outputs;
  splatter->Begin(views, &outputs);
  // Two chunks, the second first: the stencil pass runs on every tile too.
  const size_t half = cloud.points.size() / 2;
  AddRange(splatter.get(), cloud, half, cloud.points.size() - half);
  AddRange(splatter.get(), cloud, 0, half);
  const SplatSummary summary = splatter->Finish();
  ExpectSame(outputs, expected);
  EXPECT_EQ(summary.landed, landed);
}

TEST_P(GlSplatterTest, ReusedOutputsKeepNothingOfTheLastFrame) {
  const std::vector<SplatView> views = MixedViews();
  const Cloud dense = MixedScan(150, 5);
  Cloud sparse;
  sparse.Add(Eigen::Vector3f(0, 0, 7), {4, 4, 4});
  sparse.Add(Eigen::Vector3f(8, 1, 1), {5, 5, 5});
  const std::unique_ptr<GlSplatter> splatter = Make();
  std::vector<SplatOutput> outputs;
  splatter->Render(dense.points, dense.colors, views, &outputs);
  splatter->Render(sparse.points, sparse.colors, views, &outputs);
  ExpectSame(outputs, Reference(sparse, views));
  // Other view sizes: new targets.
  const std::vector<SplatView> cube = CubeMapViews(20);
  splatter->Render(dense.points, dense.colors, cube, &outputs);
  ExpectSame(outputs, Reference(dense, cube));
}

TEST_P(GlSplatterTest, RejectsBadCalls) {
  const std::unique_ptr<GlSplatter> splatter = Make();
  const std::vector<Eigen::Vector3f> points = {Eigen::Vector3f(0, 0, 1)};
  const std::vector<geom::Rgb8> colors = {{1, 2, 3}};
  EXPECT_THROW(splatter->Add(points, colors, 0), std::logic_error);
  EXPECT_THROW(splatter->Finish(), std::logic_error);
  std::vector<SplatOutput> outputs;
  SplatView distorted = PinholeView(8, 8, 4.0);
  distorted.camera.model = geom::CameraModel::kSimpleRadial;
  distorted.camera.params = {4.0, 4.0, 4.0, 0.1};
  EXPECT_THROW(splatter->Begin({&distorted, 1}, &outputs), std::invalid_argument);
  EXPECT_THROW(splatter->Add(points, colors, 0), std::logic_error);  // the failed Begin began none
  const SplatView view = PinholeView(8, 8, 4.0);
  splatter->Begin({&view, 1}, &outputs);
  EXPECT_THROW(splatter->Add(points, {}, 0), std::invalid_argument);
  EXPECT_THROW(splatter->Add(points, colors, -1), std::invalid_argument);
  EXPECT_THROW(splatter->Add(points, colors, int64_t{1} << 31), std::invalid_argument);
  splatter->Add(points, colors, (int64_t{1} << 31) - 1);
  const SplatSummary summary = splatter->Finish();
  EXPECT_EQ(summary.points, 1);
  EXPECT_EQ(outputs[0].index(4, 4), std::numeric_limits<int32_t>::max());
  EXPECT_THROW(GlSplatter(GetParam(), SplatOptions{.near_z = 0.0f}), std::invalid_argument);
  EXPECT_THROW(GlSplatter(GetParam(), {}, GlSplatterOptions{.max_tile_size = -1}),
               std::invalid_argument);
}

TEST_P(GlSplatterTest, TheFactoryMakesIt) {
  const SplatBackend backend =
      GetParam() == GlContext::kOsMesa ? SplatBackend::kOsMesa : SplatBackend::kEgl;
  SplatBackend chosen = SplatBackend::kAuto;
  const std::unique_ptr<Splatter> splatter = CreateSplatter(backend, {}, &chosen);
  EXPECT_EQ(chosen, backend);
  EXPECT_NE(dynamic_cast<GlSplatter*>(splatter.get()), nullptr);
  const std::vector<SplatView> views = CubeMapViews(8);
  const std::vector<Eigen::Vector3f> points = {Eigen::Vector3f(5, 0, 0)};
  const std::vector<geom::Rgb8> colors = {{1, 2, 3}};
  std::vector<SplatOutput> outputs;
  EXPECT_EQ(splatter->Render(points, colors, views, &outputs).landed, 1);
  EXPECT_EQ(outputs[0].index(4, 4), 0);
}

INSTANTIATE_TEST_SUITE_P(Contexts, GlSplatterTest,
                         ::testing::Values(GlContext::kOsMesa, GlContext::kEgl),
                         [](const ::testing::TestParamInfo<GlContext>& param_info) {
                           return ContextName(param_info.param);
                         });

TEST(GlSplatterContextsTest, OsMesaAndEglTakeTurnsOnOneThread) {
  try {
    internal::CreateOsMesaGl();
    internal::CreateEglGl();
  } catch (const std::runtime_error& error) {
    GTEST_SKIP() << "needs both contexts: " << error.what();
  }
  const Cloud cloud = MixedScan(120, 6);
  const std::vector<SplatView> views = MixedViews();
  GlSplatter osmesa(GlContext::kOsMesa), egl(GlContext::kEgl);
  std::vector<SplatOutput> osmesa_outputs, egl_outputs;
  osmesa.Begin(views, &osmesa_outputs);
  egl.Begin(views, &egl_outputs);
  const size_t half = cloud.points.size() / 2;
  for (GlSplatter* splatter : {&osmesa, &egl}) {
    splatter->Add(std::span(cloud.points).first(half), std::span(cloud.colors).first(half), 0);
  }
  for (GlSplatter* splatter : {&egl, &osmesa}) {
    splatter->Add(std::span(cloud.points).subspan(half), std::span(cloud.colors).subspan(half),
                  static_cast<int64_t>(half));
  }
  osmesa.Finish();
  egl.Finish();
  const std::vector<SplatOutput> expected = Reference(cloud, views);
  ExpectSame(osmesa_outputs, expected);
  ExpectSame(egl_outputs, expected);
}

TEST(GlSplatterEglDisplaysTest, EveryEglDisplayGivesTheReferenceImages) {
  // A software EGL device takes EGL_PLATFORM_DEVICE_EXT, the path a GPU's device takes, so a
  // machine without a GPU still tests that path (Mesa lists one here). A GPU whose driver lacks
  // OpenGL 4.5 core may refuse; Mesa's software device must not.
  const std::vector<std::string> displays = EglDisplays();
  if (displays.empty()) GTEST_SKIP() << "no EGL display here";
  const Cloud cloud = MixedScan(120, 6);
  const std::vector<SplatView> views = MixedViews();
  const std::vector<SplatOutput> expected = Reference(cloud, views);
  int rendered = 0;
  for (const std::string& display : displays) {
    SCOPED_TRACE(display);
    std::unique_ptr<GlSplatter> splatter;
    try {
      splatter = std::make_unique<GlSplatter>(GlContext::kEgl, SplatOptions{},
                                              GlSplatterOptions{.egl_display = display});
    } catch (const std::runtime_error& error) {
      if (display.ends_with("(software)")) ADD_FAILURE() << error.what();
      std::printf("%s: no context (%s)\n", display.c_str(), error.what());
      continue;
    }
    EXPECT_EQ(splatter->renderer().rfind(display + ": ", 0), 0u) << splatter->renderer();
    std::printf("%s\n", splatter->renderer().c_str());
    std::vector<SplatOutput> outputs;
    splatter->Render(cloud.points, cloud.colors, views, &outputs);
    ExpectSame(outputs, expected);
    ++rendered;
  }
  EXPECT_GT(rendered, 0);
}

TEST(GlSplatterEglDisplaysTest, UnknownDisplayOrOsMesaWithADisplayIsAnError) {
  const std::vector<std::string> displays = EglDisplays();
  if (displays.empty()) GTEST_SKIP() << "no EGL display here";
  try {
    GlSplatter splatter(GlContext::kEgl, {}, GlSplatterOptions{.egl_display = "EGL device 99"});
    ADD_FAILURE() << "no error for an unknown display";
  } catch (const std::runtime_error& error) {
    const std::string message = error.what();
    EXPECT_NE(message.find("no display 'EGL device 99'"), std::string::npos) << message;
    EXPECT_NE(message.find(displays.front()), std::string::npos) << message;
  }
  EXPECT_THROW(GlSplatter(GlContext::kOsMesa, {}, GlSplatterOptions{.egl_display = displays[0]}),
               std::invalid_argument);
}

}  // namespace
}  // namespace scanmerge::render
