// What the splatter tests of every backend share: a point cloud, the rule of splat.h run point by
// point as the reference, a bit-for-bit comparison, and a mixed scan with the views it goes into.
#pragma once

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstdint>
#include <limits>
#include <numbers>
#include <random>
#include <span>
#include <vector>

#include <gtest/gtest.h>
#include <Eigen/Geometry>

#include "geom/camera.h"
#include "geom/rigid3.h"
#include "render/cube_map.h"
#include "render/splat.h"

namespace scanmerge::render::splat_test {

inline constexpr float kInf = std::numeric_limits<float>::infinity();

struct Cloud {
  std::vector<Eigen::Vector3f> points;
  std::vector<geom::Rgb8> colors;

  void Add(const Eigen::Vector3f& p, const geom::Rgb8& c) {
    points.push_back(p);
    colors.push_back(c);
  }
};

inline SplatView PinholeView(int width, int height, double f,
                             const geom::Rigid3& cam_from_scan = {}) {
  return {geom::Camera::Pinhole(1, width, height, f, f, 0.5 * width, 0.5 * height), cam_from_scan};
}

// The rule of splat.h run point by point through SplatProjection::Project into a plain z-buffer,
// with the number of (point, view) pairs that land.
inline std::vector<SplatOutput> Reference(const Cloud& cloud, std::span<const SplatView> views,
                                          int64_t* landed = nullptr) {
  std::vector<SplatOutput> outputs(views.size());
  if (landed != nullptr) *landed = 0;
  for (size_t v = 0; v < views.size(); ++v) {
    const SplatProjection projection = SplatProjection::FromView(views[v], SplatOptions().near_z);
    const int w = projection.width, h = projection.height;
    SplatOutput& out = outputs[v];
    out.rgb = Image<geom::Rgb8>(w, h, geom::Rgb8{0, 0, 0});
    out.depth = Image<float>(w, h, kInf);
    out.index = Image<int32_t>(w, h, -1);
    out.mask = Image<uint8_t>(w, h, 0);
    for (size_t i = 0; i < cloud.points.size(); ++i) {
      int x, y;
      float z;
      if (!projection.Project(cloud.points[i], &x, &y, &z)) continue;
      if (landed != nullptr) ++*landed;
      const int32_t index = static_cast<int32_t>(i);
      if (out.mask(x, y) &&
          (z > out.depth(x, y) || (z == out.depth(x, y) && index > out.index(x, y)))) {
        continue;
      }
      out.rgb(x, y) = cloud.colors[i];
      out.depth(x, y) = z;
      out.index(x, y) = index;
      out.mask(x, y) = 1;
    }
  }
  return outputs;
}

inline int64_t Covered(const std::vector<SplatOutput>& outputs) {
  int64_t covered = 0;
  for (const SplatOutput& out : outputs) {
    covered += std::count(out.mask.pixels.begin(), out.mask.pixels.end(), 1);
  }
  return covered;
}

// Bit for bit, depth compared as bits so that +inf and every float are matched exactly.
inline void ExpectSame(const std::vector<SplatOutput>& actual,
                       const std::vector<SplatOutput>& expected) {
  ASSERT_EQ(actual.size(), expected.size());
  for (size_t v = 0; v < actual.size(); ++v) {
    const SplatOutput& a = actual[v];
    const SplatOutput& e = expected[v];
    ASSERT_EQ(a.depth.width, e.depth.width);
    ASSERT_EQ(a.depth.height, e.depth.height);
    ASSERT_EQ(a.rgb.pixels.size(), e.rgb.pixels.size());
    ASSERT_EQ(a.index.pixels.size(), e.index.pixels.size());
    ASSERT_EQ(a.mask.pixels.size(), e.mask.pixels.size());
    int64_t differences = 0;
    for (size_t i = 0; i < e.depth.pixels.size(); ++i) {
      if (std::bit_cast<uint32_t>(a.depth.pixels[i]) !=
              std::bit_cast<uint32_t>(e.depth.pixels[i]) ||
          a.index.pixels[i] != e.index.pixels[i] || a.rgb.pixels[i] != e.rgb.pixels[i] ||
          a.mask.pixels[i] != e.mask.pixels[i]) {
        if (++differences <= 3) {
          ADD_FAILURE() << "view " << v << " pixel (" << i % e.depth.width << ", "
                        << i / e.depth.width << "): index " << a.index.pixels[i] << " vs "
                        << e.index.pixels[i] << ", depth " << a.depth.pixels[i] << " vs "
                        << e.depth.pixels[i];
        }
      }
    }
    EXPECT_EQ(differences, 0) << "view " << v;
  }
}

// Points on and off a sphere of radius ~10 m in scan order, with outliers, points behind, near the
// camera, on cube edges and corners, non-finite ones, and every 7th point again further on with

// Points on and off a sphere of radius ~10 m in scan order, with outliers, points behind, near the
// camera, on cube edges and corners, and non-finite ones: rings x rings sphere points, then the
// rest.
inline Cloud MixedScan(int rings, uint32_t seed) {
  Cloud cloud;
  std::mt19937 random(seed);
  std::uniform_real_distribution<double> uniform(0.0, 1.0);
  for (int r = 0; r < rings; ++r) {
    const double elevation = -0.5 * std::numbers::pi + std::numbers::pi * (r + 0.5) / rings;
    for (int j = 0; j < rings; ++j) {
      const double azimuth = 2.0 * std::numbers::pi * j / rings;
      const double radius = 10.0 + 0.5 * uniform(random);
      cloud.Add(Eigen::Vector3d(radius * std::cos(elevation) * std::cos(azimuth),
                                radius * std::cos(elevation) * std::sin(azimuth),
                                radius * std::sin(elevation))
                    .cast<float>(),
                geom::Rgb8{static_cast<uint8_t>(r), static_cast<uint8_t>(j),
                           static_cast<uint8_t>(random())});
    }
  }
  for (int i = 0; i < 2000; ++i) {
    cloud.Add(Eigen::Vector3f(40 * uniform(random) - 20, 40 * uniform(random) - 20,
                              40 * uniform(random) - 20),
              geom::Rgb8{1, 2, 3});
  }
  for (float a : {-3.0f, 3.0f}) {
    for (float b : {-3.0f, 3.0f}) {
      for (float c : {-3.0f, -1.0f, 0.0f, 2.0f, 3.0f}) {
        cloud.Add(Eigen::Vector3f(a, b, c), geom::Rgb8{9, 9, 9});
        cloud.Add(Eigen::Vector3f(c, a, b), geom::Rgb8{8, 8, 8});
        cloud.Add(Eigen::Vector3f(a, c, b), geom::Rgb8{7, 7, 7});
      }
    }
  }
  cloud.Add(Eigen::Vector3f(0, 0, 0), geom::Rgb8{6, 6, 6});
  cloud.Add(Eigen::Vector3f(1e-4f, 0, 0), geom::Rgb8{6, 6, 6});
  const float nan = std::numeric_limits<float>::quiet_NaN();
  cloud.Add(Eigen::Vector3f(nan, 1, 1), geom::Rgb8{5, 5, 5});
  cloud.Add(Eigen::Vector3f(kInf, 0, 0), geom::Rgb8{5, 5, 5});
  cloud.Add(Eigen::Vector3f(0, -kInf, 3), geom::Rgb8{5, 5, 5});
  return cloud;
}

// A cube map, a tilted off-centre pinhole view and a small one that sees only part of the scene.
inline std::vector<SplatView> MixedViews(int face_size) {
  std::vector<SplatView> views = CubeMapViews(face_size);
  const Eigen::Quaterniond tilt(Eigen::AngleAxisd(0.4, Eigen::Vector3d(1, 2, 0.5).normalized()));
  views.push_back(PinholeView(150, 90, 70.0, geom::Rigid3(tilt, Eigen::Vector3d(0.5, -1, 2))));
  views.push_back({geom::Camera::Pinhole(2, 33, 17, 40, 45, 3.5, 20),
                   geom::Rigid3(Eigen::Quaterniond::Identity(), Eigen::Vector3d(0, 0, 1))});
  return views;
}

}  // namespace scanmerge::render::splat_test
