#include "sim/laser_scanner.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <memory>
#include <set>
#include <vector>

#include <gtest/gtest.h>

#include "render/parallel.h"
#include "render/ray_caster.h"
#include "sim/scene.h"
#include "sim/texture.h"
#include "sim/view_renderer.h"

namespace scanmerge::sim {
namespace {

using Eigen::Vector3d;
using Eigen::Vector3f;

constexpr double kDeg = M_PI / 180.0;

// A scene, its caster and a renderer, built once the primitives are in.
struct World {
  Scene scene;
  SceneBuilder builder{&scene};
  int grey = builder.AddMaterial(Grey());
  std::unique_ptr<render::RayCaster> caster;
  std::unique_ptr<ViewRenderer> renderer;

  static Material Grey() {
    Material m;
    m.name = "grey";
    m.kind = MaterialKind::kUniform;
    m.base = Rgb::Constant(0.5f);
    return m;
  }

  void AddFloor(double half_size) {
    const double h = half_size;
    builder.AddPolygon({{-h, -h, 0}, {h, -h, 0}, {h, h, 0}, {-h, h, 0}}, Vector3d::UnitX(), grey,
                       0);
  }

  void Commit() {
    builder.Finish();
    caster = std::make_unique<render::RayCaster>(std::span<const geom::Mesh>(&scene.mesh, 1));
    renderer = std::make_unique<ViewRenderer>(scene, *caster);
  }
};

LaserScannerOptions Coarse(double step_deg) {
  LaserScannerOptions options;
  options.angular_step_deg = step_deg;
  return options;
}

double Sigma(const LaserScannerOptions& options, double range) {
  return options.range_noise + options.range_noise_ppm * 1e-6 * range;
}

// The scan-frame direction of grid cell (row, col), as the scanner's grid defines it.
Vector3d CellDirection(const LaserScannerOptions& options, uint32_t row, uint32_t col) {
  const double el = (options.min_elevation_deg + row * options.angular_step_deg) * kDeg;
  const double az = 2.0 * M_PI * col / options.NumColumns();
  return Vector3d(std::cos(el) * std::cos(az), std::cos(el) * std::sin(az), std::sin(el));
}

geom::Rigid3 Pose(double yaw_deg, double tilt_deg, const Vector3d& position) {
  const Eigen::Quaterniond r(Eigen::AngleAxisd(yaw_deg * kDeg, Vector3d::UnitZ()) *
                             Eigen::AngleAxisd(tilt_deg * kDeg, Vector3d(1, 2, 0).normalized()));
  return geom::Rigid3(r, position);
}

TEST(LaserScannerOptions, GridSize) {
  const LaserScannerOptions defaults;
  EXPECT_EQ(defaults.NumColumns(), 1800);  // 360 / 0.2
  EXPECT_EQ(defaults.NumRows(), 726);      // (90 + 55) / 0.2 + 1, both ends included
  EXPECT_EQ(Coarse(1.0).NumColumns(), 360);
  EXPECT_EQ(Coarse(1.0).NumRows(), 146);
  EXPECT_EQ(Coarse(0.7).NumColumns(), 514);
  EXPECT_EQ(Coarse(0.7).NumRows(), 208);
}

TEST(LaserScannerOptions, CheckRejectsBadValues) {
  EXPECT_NO_THROW(LaserScannerOptions().Check());
  LaserScannerOptions o;
  o.angular_step_deg = 0.0;
  EXPECT_THROW(o.Check(), std::invalid_argument);
  o = {};
  o.min_elevation_deg = 95.0;
  EXPECT_THROW(o.Check(), std::invalid_argument);
  o = {};
  o.min_range = 200.0;
  EXPECT_THROW(o.Check(), std::invalid_argument);
  o = {};
  o.range_noise = -1e-3;
  EXPECT_THROW(o.Check(), std::invalid_argument);
  PriorPoseOptions p;
  p.heading_sigma_deg = std::nan("");
  EXPECT_THROW(p.Check(), std::invalid_argument);
}

TEST(LaserScanner, FloorPointsLieOnTheFloorWithinRange) {
  World world;
  world.AddFloor(100.0);
  world.Commit();
  LaserScannerOptions options = Coarse(1.0);
  options.max_range = 30.0;
  const geom::Rigid3 world_from_scan = Pose(30.0, 0.0, Vector3d(3, -2, 1.5));
  const geom::Scan scan = SimulateScan(*world.renderer, world_from_scan, false, options, 1);
  ASSERT_TRUE(scan.IsConsistent());
  EXPECT_EQ(scan.grid_rows, 146u);
  EXPECT_EQ(scan.grid_cols, 360u);
  // Rows from -55 to -3 degrees reach the floor within 30 m (1.5 / sin 3 = 28.7 m; 1.5 / sin 2 = 43
  // m).
  EXPECT_EQ(scan.size(), 53u * 360u);
  for (size_t i = 0; i < scan.size(); ++i) {
    const Vector3d p = scan.points.xyz[i].cast<double>();
    const double range = p.norm();
    EXPECT_LE(range, options.max_range + 5 * Sigma(options, range));
    EXPECT_GE(range, options.min_range);
    ASSERT_LE(scan.Row(i), 52u);
    const Vector3d w = world_from_scan * p;
    ASSERT_NEAR(w.z(), 0.0, 5 * Sigma(options, range)) << i;
  }
}

TEST(LaserScanner, NearSurfacesBlockTheBeamInsideTheMinimumRange) {
  // A wall 0.3 m in front of the scanner, inside its 0.4 m minimum range, and a floor on both
  // sides: the wall returns nothing, and nothing behind it can be seen either.
  World world;
  world.AddFloor(50.0);
  world.builder.AddPolygon({{0.3, -50, 0}, {0.3, 50, 0}, {0.3, 50, 10}, {0.3, -50, 10}},
                           Vector3d::UnitY(), world.grey, 0);
  world.Commit();
  LaserScannerOptions options = Coarse(2.0);
  options.max_range = 30.0;
  const geom::Scan scan =
      SimulateScan(*world.renderer, Pose(0, 0, Vector3d(0, 0, 1.5)), false, options, 2);
  ASSERT_GT(scan.size(), 1000u);
  size_t behind = 0, too_near = 0;
  for (const Eigen::Vector3f& p : scan.points.xyz) {
    behind += p.x() > 0.31f;
    too_near += p.cast<double>().norm() < options.min_range - 5 * Sigma(options, options.min_range);
  }
  EXPECT_EQ(behind, 0u);
  EXPECT_EQ(too_near, 0u);
}

TEST(LaserScanner, RangeNoiseIsOneMillimetrePlusTenPpm) {
  for (const double radius : {8.0, 90.0}) {
    World world;
    Ellipsoid sphere;
    sphere.center = Vector3d(1, 2, 3);
    sphere.radii = Vector3d::Constant(radius);
    sphere.subdivisions = 4;
    world.builder.AddEllipsoid(sphere, world.grey, 0);
    world.Commit();
    const LaserScannerOptions options = Coarse(2.0);
    const geom::Rigid3 world_from_scan = Pose(-20.0, 4.0, sphere.center + Vector3d(0.2, -0.1, 0.3));
    const geom::Scan scan = SimulateScan(*world.renderer, world_from_scan, false, options, 3);
    ASSERT_EQ(scan.size(), static_cast<size_t>(options.NumRows() * options.NumColumns()));

    // The noiseless range of each point's beam, from the same caster: the facets are not the
    // sphere.
    std::vector<render::Ray> rays(scan.size());
    for (size_t i = 0; i < scan.size(); ++i) {
      rays[i].origin = world_from_scan.translation.cast<float>();
      rays[i].direction =
          (world_from_scan.rotation * CellDirection(options, scan.Row(i), scan.Col(i)))
              .cast<float>();
    }
    std::vector<render::Hit> hits(rays.size());
    world.caster->Intersect(rays, hits);
    double sum = 0.0, sum2 = 0.0;
    for (size_t i = 0; i < scan.size(); ++i) {
      ASSERT_TRUE(hits[i].valid());
      const double e = scan.points.xyz[i].cast<double>().norm() - hits[i].t;
      sum += e;
      sum2 += e * e;
    }
    const double n = static_cast<double>(scan.size());
    const double mean = sum / n;
    const double sigma = std::sqrt(sum2 / n - mean * mean);
    const double expected = Sigma(options, radius);
    EXPECT_NEAR(sigma, expected, 0.1 * expected) << "radius " << radius;
    EXPECT_NEAR(mean, 0.0, 5.0 * expected / std::sqrt(n)) << "radius " << radius;
  }
}

// A closed room (a box seen from inside) around a tilted, turned scanner.
struct Room {
  World world;
  Eigen::AlignedBox3d box{Vector3d(-4, -2, 0), Vector3d(6, 6, 4)};
  Room() {
    world.builder.AddBox(Box::Aligned(box.min(), box.max()), world.grey, 0);
    world.Commit();
  }
  double DistanceToWalls(const Vector3d& w) const {
    double d = std::numeric_limits<double>::infinity();
    for (int k = 0; k < 3; ++k)
      d = std::min({d, std::abs(w[k] - box.min()[k]), std::abs(w[k] - box.max()[k])});
    return d;
  }
};

TEST(LaserScanner, PointsAreInTheScanFrameOnTheirGridCells) {
  Room room;
  const LaserScannerOptions options = Coarse(1.5);
  const geom::Rigid3 world_from_scan = Pose(40.0, 3.0, Vector3d(1, 2, 1.5));
  const geom::Scan scan = SimulateScan(*room.world.renderer, world_from_scan, false, options, 4);
  ASSERT_TRUE(scan.IsConsistent());
  ASSERT_EQ(scan.size(),
            static_cast<size_t>(options.NumRows() * options.NumColumns()));  // closed room
  ASSERT_EQ(scan.points.rgb.size(), scan.size());
  ASSERT_EQ(scan.points.intensity.size(), scan.size());
  std::set<uint32_t> cells(scan.grid_index.begin(), scan.grid_index.end());
  EXPECT_EQ(cells.size(), scan.size());
  size_t off_walls_unmapped = 0;
  for (size_t i = 0; i < scan.size(); ++i) {
    const Vector3d p = scan.points.xyz[i].cast<double>();
    const double range = p.norm();
    // On the room's walls once mapped to the world ...
    ASSERT_LT(room.DistanceToWalls(world_from_scan * p), 5 * Sigma(options, range) + 1e-5) << i;
    off_walls_unmapped += room.DistanceToWalls(p) > 0.01;
    // ... and along the direction of its grid cell in the scan frame.
    const Vector3d dir = CellDirection(options, scan.Row(i), scan.Col(i));
    ASSERT_LT((p / range - dir).norm(), 1e-5) << i;
  }
  EXPECT_GT(off_walls_unmapped, scan.size() / 2);  // the frames differ, so the test can tell
}

TEST(LaserScanner, ColourAndIntensityFollowTheSurface) {
  Room room;
  const LaserScannerOptions options = Coarse(2.0);
  const geom::Rigid3 world_from_scan = Pose(-70.0, 2.0, Vector3d(0, 1, 1.4));
  const Lighting& light = room.world.scene.lighting;
  for (const bool indoor : {false, true}) {
    const geom::Scan scan = SimulateScan(*room.world.renderer, world_from_scan, indoor, options, 5);
    // The floor, lit by the ambient only (the ceiling hides the sun), exposed for the station.
    const geom::Rgb8 floor_rgb = ViewRenderer::ToSrgb8(
        room.world.renderer->Exposure(indoor) * 0.5f * light.sky_color * light.sky_intensity);
    size_t floor_points = 0;
    for (size_t i = 0; i < scan.size(); ++i) {
      ASSERT_GE(scan.points.intensity[i], 0.0f);
      ASSERT_LE(scan.points.intensity[i], 1.0f);
      const Vector3d w = world_from_scan * scan.points.xyz[i].cast<double>();
      const bool near_a_wall = (w.head<2>() - room.box.min().head<2>()).minCoeff() < 0.05 ||
                               (room.box.max().head<2>() - w.head<2>()).minCoeff() < 0.05;
      if (std::abs(w.z()) > 0.01 || near_a_wall) continue;
      ++floor_points;
      // Albedo luminance 0.5 times the cosine of incidence.
      const Vector3d beam =
          world_from_scan.rotation * CellDirection(options, scan.Row(i), scan.Col(i));
      ASSERT_NEAR(scan.points.intensity[i], 0.5 * std::abs(beam.z()), 1e-4) << i;
      for (int c = 0; c < 3; ++c) ASSERT_NEAR(scan.points.rgb[i][c], floor_rgb[c], 1) << i;
    }
    EXPECT_GT(floor_points, 1000u);
  }
}

TEST(LaserScanner, DeterministicForASeed) {
  Room room;
  const LaserScannerOptions options = Coarse(2.0);
  const geom::Rigid3 pose = Pose(10.0, 1.0, Vector3d(0, 0, 1.5));
  const geom::Scan a = SimulateScan(*room.world.renderer, pose, false, options, 9);
  const geom::Scan b = SimulateScan(*room.world.renderer, pose, false, options, 9);
  const geom::Scan c = SimulateScan(*room.world.renderer, pose, false, options, 10);
  EXPECT_EQ(a.points.xyz, b.points.xyz);
  EXPECT_EQ(a.points.rgb, b.points.rgb);
  EXPECT_EQ(a.points.intensity, b.points.intensity);
  EXPECT_EQ(a.grid_index, b.grid_index);
  ASSERT_EQ(a.grid_index, c.grid_index);  // the same cells, other noise
  EXPECT_NE(a.points.xyz, c.points.xyz);
}

TEST(LaserScanner, ThreadCountDoesNotChangeTheScan) {
  Room room;
  const LaserScannerOptions options = Coarse(1.0);
  const geom::Rigid3 pose = Pose(30.0, 1.0, Vector3d(0, 0, 1.5));
  render::SetDefaultThreads(1);
  const geom::Scan one = SimulateScan(*room.world.renderer, pose, false, options, 9);
  render::SetDefaultThreads(2);
  const geom::Scan two = SimulateScan(*room.world.renderer, pose, false, options, 9);
  render::SetDefaultThreads(0);
  ASSERT_GT(one.size(), 10000u);  // several of the parallel shading's chunks
  EXPECT_EQ(one.points.xyz, two.points.xyz);
  EXPECT_EQ(one.points.rgb, two.points.rgb);
  EXPECT_EQ(one.points.intensity, two.points.intensity);
  EXPECT_EQ(one.grid_index, two.grid_index);
}

TEST(PerturbPrior, LevelWithHeadingAndPositionErrorsOfTheConfiguredSigma) {
  const geom::Rigid3 pose = Pose(50.0, 2.5, Vector3d(10, -4, 1.7));
  const Vector3d x_axis = pose.rotation * Vector3d::UnitX();
  const double heading = std::atan2(x_axis.y(), x_axis.x());
  const PriorPoseOptions options;  // 0.2 m, 3 degrees
  const int n = 4000;
  double sh = 0, sh2 = 0, sx = 0, sx2 = 0, sy = 0, sy2 = 0, sxy = 0;
  for (int seed = 0; seed < n; ++seed) {
    const geom::Rigid3 prior = PerturbPrior(pose, options, seed);
    ASSERT_LT((prior.rotation * Vector3d::UnitZ() - Vector3d::UnitZ()).norm(), 1e-12);
    ASSERT_EQ(prior.translation.z(), pose.translation.z());
    const Vector3d px = prior.rotation * Vector3d::UnitX();
    const double dh = std::remainder(std::atan2(px.y(), px.x()) - heading, 2.0 * M_PI) / kDeg;
    const double dx = prior.translation.x() - pose.translation.x();
    const double dy = prior.translation.y() - pose.translation.y();
    sh += dh, sh2 += dh * dh, sx += dx, sx2 += dx * dx, sy += dy, sy2 += dy * dy, sxy += dx * dy;
  }
  auto sd = [&](double s, double s2) { return std::sqrt(s2 / n - (s / n) * (s / n)); };
  EXPECT_NEAR(sd(sh, sh2), options.heading_sigma_deg, 0.1 * options.heading_sigma_deg);
  EXPECT_NEAR(sd(sx, sx2), options.position_sigma, 0.1 * options.position_sigma);
  EXPECT_NEAR(sd(sy, sy2), options.position_sigma, 0.1 * options.position_sigma);
  EXPECT_NEAR(sh / n, 0.0, 5 * options.heading_sigma_deg / std::sqrt(n));
  EXPECT_NEAR(sx / n, 0.0, 5 * options.position_sigma / std::sqrt(n));
  EXPECT_NEAR(sxy / n, 0.0, 5 * options.position_sigma * options.position_sigma / std::sqrt(n));

  // With no error the prior is the level pose at the true heading and position.
  PriorPoseOptions none;
  none.position_sigma = 0.0;
  none.heading_sigma_deg = 0.0;
  const geom::Rigid3 exact = PerturbPrior(pose, none, 1);
  EXPECT_LT((exact.translation - pose.translation).norm(), 1e-15);
  const Vector3d ex = exact.rotation * Vector3d::UnitX();
  EXPECT_NEAR(std::atan2(ex.y(), ex.x()), heading, 1e-12);
  EXPECT_EQ(PerturbPrior(pose, options, 7).translation, PerturbPrior(pose, options, 7).translation);
}

}  // namespace
}  // namespace scanmerge::sim
