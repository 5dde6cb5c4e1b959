// The GL splatter (OSMesa and EGL) against the CPU one on the same laser scan: a procedural
// outdoor scene (ground, buildings, columns) scanned by casting a Deserno sphere of beams from a
// scanner 1.6 m above the ground, in scan order, into the six faces of its cube map and an
// aerial-like view from 60 m up. Issue 5's bar: RGB mean abs diff <= 1/255 and the same winning
// index on >= 99.5 % of the covered pixels; the rule of splat.h is exact, so all of them agree.
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <memory>
#include <ostream>
#include <stdexcept>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <Eigen/Geometry>

#include "geom/mesh.h"
#include "geom/rigid3.h"
#include "render/camera_rays.h"
#include "render/cpu_splatter.h"
#include "render/cube_map.h"
#include "render/gl_context.h"
#include "render/gl_splatter.h"
#include "render/ray_caster.h"
#include "render/splat.h"

namespace scanmerge::render {

void PrintTo(GlContext context, std::ostream* os) {
  *os << (context == GlContext::kOsMesa ? "OSMesa" : "EGL");
}

namespace {

struct Scan {
  std::vector<Eigen::Vector3f> points;
  std::vector<geom::Rgb8> colors;
};

// An axis-aligned box as 12 triangles.
void AddBox(const Eigen::Vector3f& lo, const Eigen::Vector3f& hi, geom::Mesh* mesh) {
  const int base = static_cast<int>(mesh->vertices.size());
  for (int i = 0; i < 8; ++i) {
    mesh->vertices.emplace_back(i & 1 ? hi.x() : lo.x(), i & 2 ? hi.y() : lo.y(),
                                i & 4 ? hi.z() : lo.z());
  }
  const int faces[12][3] = {{0, 2, 1}, {1, 2, 3}, {4, 5, 6}, {5, 7, 6}, {0, 1, 4}, {1, 5, 4},
                            {2, 6, 3}, {3, 6, 7}, {0, 4, 2}, {2, 4, 6}, {1, 3, 5}, {3, 7, 5}};
  for (const auto& f : faces) {
    mesh->triangles.emplace_back(base + f[0], base + f[1], base + f[2]);
  }
}

// The scene in the scan frame (the scanner at the origin, Z up, the ground at z = -1.6).
geom::Mesh Scene() {
  geom::Mesh mesh;
  AddBox({-60, -60, -1.7f}, {60, 60, -1.6f}, &mesh);
  AddBox({8, -6, -1.6f}, {16, 5, 7}, &mesh);    // a hall
  AddBox({-14, 4, -1.6f}, {-6, 12, 4}, &mesh);  // a house
  AddBox({-3, -20, -1.6f}, {12, -15, 10}, &mesh);
  for (int i = 0; i < 8; ++i) {  // a colonnade
    const float x = -10.0f + 2.5f * i;
    AddBox({x, 7, -1.6f}, {x + 0.5f, 7.5f, 3}, &mesh);
  }
  AddBox({-5, -4, -1.6f}, {-4, -3, -0.6f}, &mesh);  // a crate near the scanner
  AddBox({-3, -2, 3}, {4, 3, 3.2f}, &mesh);         // a canopy over it: the +Z face sees it
  return mesh;
}

const Scan& LaserScan() {
  static const Scan scan = [] {
    const geom::Mesh mesh = Scene();
    RayCaster caster({&mesh, 1});
    const SphereCast cast = CastSphere(caster, Eigen::Vector3f::Zero(), 500000, 80.0f);
    Scan result;
    for (size_t i = 0; i < cast.hits.size(); ++i) {
      const Hit& hit = cast.hits[i];
      if (!hit.valid()) continue;
      const Eigen::Vector3f p = hit.t * cast.directions[i];
      // Colour from the face and a 0.5 m checker, so that neighbouring pixels differ.
      const int checker =
          (static_cast<int>(std::floor(2 * p.x())) + static_cast<int>(std::floor(2 * p.y())) +
           static_cast<int>(std::floor(2 * p.z()))) &
          1;
      result.points.push_back(p);
      result.colors.push_back(geom::Rgb8{static_cast<uint8_t>(40 * (hit.prim_id % 6) + 30),
                                         static_cast<uint8_t>(checker ? 220 : 60),
                                         static_cast<uint8_t>((hit.prim_id * 37) % 256)});
    }
    return result;
  }();
  return scan;
}

// The cube map at the scanner and a 800 x 600 view from 60 m up, 20 m to the side, looking at the
// scanner.
std::vector<SplatView> Views() {
  std::vector<SplatView> views = CubeMapViews(400);
  const Eigen::Vector3d centre(-20, 5, 60);
  const Eigen::Vector3d forward = (-centre).normalized();
  const Eigen::Vector3d right = forward.cross(Eigen::Vector3d::UnitZ()).normalized();
  const Eigen::Vector3d down = forward.cross(right);
  Eigen::Matrix3d cam_from_scan;
  cam_from_scan << right.transpose(), down.transpose(), forward.transpose();
  const Eigen::Quaterniond rotation(cam_from_scan);
  views.push_back({geom::Camera::Pinhole(7, 800, 600, 700, 700, 400, 300),
                   geom::Rigid3(rotation, -(rotation * centre))});
  return views;
}

struct Agreement {
  int64_t covered = 0;        // pixels real in either
  int64_t same_index = 0;     // of those, with the same winning index
  int64_t same_mask = 0;      // pixels real in both or in neither
  double rgb_abs_diff = 0;    // mean over covered pixels and channels, in 1/255
  int64_t depth_differs = 0;  // covered pixels whose depth bits differ
};

Agreement Compare(const SplatOutput& a, const SplatOutput& b) {
  Agreement agreement;
  double diff = 0;
  for (size_t i = 0; i < a.index.pixels.size(); ++i) {
    agreement.same_mask += a.mask.pixels[i] == b.mask.pixels[i];
    if (!a.mask.pixels[i] && !b.mask.pixels[i]) continue;
    ++agreement.covered;
    agreement.same_index += a.index.pixels[i] == b.index.pixels[i];
    agreement.depth_differs += a.depth.pixels[i] != b.depth.pixels[i];
    for (int c = 0; c < 3; ++c) diff += std::abs(a.rgb.pixels[i][c] - b.rgb.pixels[i][c]);
  }
  agreement.rgb_abs_diff = agreement.covered > 0 ? diff / (3.0 * agreement.covered) : 0.0;
  return agreement;
}

class SplatBackendsTest : public ::testing::TestWithParam<GlContext> {
 protected:
  void SetUp() override {
    try {
      GetParam() == GlContext::kOsMesa ? internal::CreateOsMesaGl() : internal::CreateEglGl();
    } catch (const std::runtime_error& error) {
      GTEST_SKIP() << "no " << (GetParam() == GlContext::kOsMesa ? "OSMesa" : "EGL")
                   << " context here: " << error.what();
    }
  }
};

TEST_P(SplatBackendsTest, GlAgreesWithCpuOnALaserScan) {
  const Scan& scan = LaserScan();
  ASSERT_GT(scan.points.size(), 200000u);
  const std::vector<SplatView> views = Views();

  CpuSplatter cpu;
  std::vector<SplatOutput> cpu_outputs;
  const SplatSummary cpu_summary = cpu.Render(scan.points, scan.colors, views, &cpu_outputs);

  // The GL splatter streams the scan in chunks, as the synth stage does.
  GlSplatter gl(GetParam());
  std::vector<SplatOutput> gl_outputs;
  gl.Begin(views, &gl_outputs);
  constexpr size_t kChunk = 100000;
  for (size_t begin = 0; begin < scan.points.size(); begin += kChunk) {
    const size_t n = std::min(kChunk, scan.points.size() - begin);
    gl.Add(std::span(scan.points).subspan(begin, n), std::span(scan.colors).subspan(begin, n),
           static_cast<int64_t>(begin));
  }
  const SplatSummary gl_summary = gl.Finish();
  EXPECT_EQ(gl_summary.points, cpu_summary.points);
  EXPECT_EQ(gl_summary.landed, cpu_summary.landed);
  EXPECT_EQ(gl_summary.covered, cpu_summary.covered);

  ASSERT_EQ(gl_outputs.size(), views.size());
  for (size_t v = 0; v < views.size(); ++v) {
    const std::string name =
        v < kCubeFaces.size() ? std::string(CubeFaceName(kCubeFaces[v])) : "aerial";
    const Agreement agreement = Compare(gl_outputs[v], cpu_outputs[v]);
    const double same =
        agreement.covered > 0 ? static_cast<double>(agreement.same_index) / agreement.covered : 1.0;
    std::printf("%s %-6s covered %7lld, same index %.4f %%, RGB mean abs diff %.4f / 255\n",
                gl.renderer().c_str(), name.c_str(), static_cast<long long>(agreement.covered),
                100.0 * same, agreement.rgb_abs_diff);
    EXPECT_GT(agreement.covered, 1000) << name;  // every view sees the scene
    EXPECT_LE(agreement.rgb_abs_diff, 1.0) << name;
    EXPECT_GE(same, 0.995) << name;
    // The rule is exact: nothing differs at all.
    EXPECT_EQ(agreement.same_index, agreement.covered) << name;
    EXPECT_EQ(agreement.same_mask, static_cast<int64_t>(gl_outputs[v].mask.pixels.size())) << name;
    EXPECT_EQ(agreement.depth_differs, 0) << name;
  }
}

INSTANTIATE_TEST_SUITE_P(Contexts, SplatBackendsTest,
                         ::testing::Values(GlContext::kOsMesa, GlContext::kEgl),
                         [](const ::testing::TestParamInfo<GlContext>& param_info) {
                           return std::string(param_info.param == GlContext::kOsMesa ? "OsMesa"
                                                                                     : "Egl");
                         });

}  // namespace
}  // namespace scanmerge::render
