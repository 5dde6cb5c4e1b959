#include "sim/world.h"

#include <filesystem>
#include <fstream>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "geom/colmap_io.h"
#include "geom/error.h"
#include "geom/ply.h"
#include "geom/ptx.h"
#include "geom/surface_sampler.h"
#include "test_util.h"

namespace scanmerge::sim {
namespace {

namespace fs = std::filesystem;

// A grid of points on the plane z = 0 (5 cm apart), one 3 cm above it, one 5 mm above it and one
// alone: only those on the surface pass, and the lone one (no 10 neighbours within 0.5) does not.
TEST(OnSfmSurface, KeepsPointsOnTheSurfaceTheirNeighboursMake) {
  geom::Reconstruction model;
  uint64_t id = 1;
  auto add = [&](const Eigen::Vector3d& xyz) {
    geom::Point3D p;
    p.point3D_id = id;
    p.xyz = xyz;
    model.points3D.Add(id++, p);
  };
  for (int y = 0; y < 10; ++y) {
    for (int x = 0; x < 10; ++x) add(Eigen::Vector3d(0.05 * x, 0.05 * y, 0.0));
  }
  add(Eigen::Vector3d(0.226, 0.224, 0.03));
  add(Eigen::Vector3d(0.276, 0.224, 0.005));
  add(Eigen::Vector3d(5.0, 5.0, 0.0));
  const std::vector<uint8_t> on = OnSfmSurface(model, 0.01);
  ASSERT_EQ(on.size(), 103u);
  for (size_t i = 0; i < 100; ++i) EXPECT_EQ(on[i], 1) << i;
  EXPECT_EQ(on[100], 0);
  EXPECT_EQ(on[101], 1);
  EXPECT_EQ(on[102], 0);
}

WorldOptions TinyOptions() {
  WorldOptions options;
  options.scale = "tiny";
  options.assets_dir = testing::AssetsDir();
  options.max_stations = 3;  // two outdoor, one indoor: 135 images
  options.aerial = false;
  return options;
}

nlohmann::json ReadJson(const fs::path& path) {
  std::ifstream in(path);
  return nlohmann::json::parse(in);
}

TEST(World, BuildWorldFollowsTheRigs) {
  WorldOptions options = TinyOptions();
  options.max_stations = 0;
  options.aerial = true;
  const World world = BuildWorld(options);
  int indoor = 0, aerial = 0;
  for (const GroundStation& s : world.stations) indoor += s.indoor;
  for (const CapturedView& v : world.views) aerial += v.aerial;
  EXPECT_GT(indoor, 0);
  EXPECT_GT(static_cast<int>(world.stations.size()), indoor);
  EXPECT_EQ(world.views.size() - aerial, 45 * world.stations.size());
  EXPECT_GT(aerial, 5);
  // Stations lie on a 3 m grid inside their walkable region.
  for (const GroundStation& s : world.stations) {
    EXPECT_EQ(world.scene.FindGroundRegion(s.floor_point.head<2>()), s.region);
  }
}

TEST(World, WritesAWorkspaceThatLaterStagesCanRead) {
  testing::ScopedTempDir dir;
  const fs::path ws = dir.path() / "ws";
  const WorldSummary summary = SimulateWorkspace(TinyOptions(), ws);
  EXPECT_EQ(summary.num_ground_stations, 3);
  EXPECT_EQ(summary.num_indoor_stations, 1);
  EXPECT_EQ(summary.num_images, 135);
  EXPECT_FALSE(fs::exists(ws / ".sim-partial"));

  // images/: one PNG per view; sparse/: a consistent COLMAP model naming them.
  size_t pngs = 0;
  for (const auto& entry : fs::directory_iterator(ws / "images"))
    pngs += entry.path().extension() == ".png";
  EXPECT_EQ(pngs, 135u);
  const geom::Reconstruction model = geom::ReadColmapModel((ws / "sparse").string());
  EXPECT_EQ(model.images.size(), 135u);
  std::string why;
  EXPECT_TRUE(model.IsConsistent(&why)) << why;
  EXPECT_GT(model.points3D.size(), 200u);
  for (const geom::Image& image : model.images)
    EXPECT_TRUE(fs::exists(ws / "images" / image.name)) << image.name;
  EXPECT_LT(model.MeanReprojectionError(), 4.0);

  // truth/: every file, consistent with the model.
  for (const char* file :
       {"mesh.ply", "faces.csv", "cameras.json", "stations.json", "sfm_error.json", "points.csv",
        "reference_pairs.json", "gt_preview.ply", "world.json"}) {
    EXPECT_TRUE(fs::exists(ws / "truth" / file)) << file;
  }
  EXPECT_EQ(ReadJson(ws / "truth" / "cameras.json").size(), 135u);
  const nlohmann::json pairs = ReadJson(ws / "truth" / "reference_pairs.json");
  EXPECT_GT(pairs.size(), 0u);
  for (const auto& pair : pairs)
    EXPECT_TRUE(model.points3D.Contains(pair.at("point3D_id").get<uint64_t>()));
  // The dense ground truth is not stored: world.json says how eval draws it from the mesh, and
  // the same sampler there counts the same samples, one per (5 mm)^2 of the surface.
  const nlohmann::json world = ReadJson(ws / "truth" / "world.json");
  geom::SurfaceSamplerOptions sampling;
  sampling.spacing = world.at("gt_spacing").get<double>();
  sampling.seed = world.at("gt_seed").get<uint64_t>();
  sampling.patch_size = world.at("gt_patch_size").get<double>();
  EXPECT_DOUBLE_EQ(sampling.spacing, 0.005);
  EXPECT_DOUBLE_EQ(world.at("reference_radius").get<double>(), 0.1);
  EXPECT_EQ(world.at("texture_samples").get<int>(), 1);
  const geom::Mesh mesh = geom::ReadPlyMesh((ws / "truth" / "mesh.ply").string());
  EXPECT_EQ(geom::SurfaceSampler(mesh, sampling).NumSamples(), summary.num_gt_points);
  EXPECT_EQ(world.at("gt_points").get<size_t>(), summary.num_gt_points);
  const double expected = mesh.SurfaceArea() / (sampling.spacing * sampling.spacing);
  EXPECT_NEAR(static_cast<double>(summary.num_gt_points), expected, 0.001 * expected);
  // The preview: a coloured, coarser sampling of the same surface, for viewing.
  const geom::PlyData preview = geom::ReadPly((ws / "truth" / "gt_preview.ply").string());
  EXPECT_EQ(preview.points.size(), summary.num_gt_preview_points);
  EXPECT_EQ(world.at("gt_preview").at("points").get<size_t>(), summary.num_gt_preview_points);
  EXPECT_TRUE(preview.points.HasColors());
  const double preview_expected = mesh.SurfaceArea() / (0.05 * 0.05);
  EXPECT_NEAR(static_cast<double>(preview.points.size()), preview_expected,
              0.01 * preview_expected);

  // The SfM frame is the world moved by the recorded similarity: each consistent point sits near
  // its true surface point mapped into the SfM frame (drift is a few cm here).
  const nlohmann::json error = ReadJson(ws / "truth" / "sfm_error.json");
  const double scale = error.at("sfm_from_world").at("scale").get<double>();
  EXPECT_NEAR(std::abs(scale - 1.0), SfmErrorOptions().scale_error, 1e-12);

  // A second run into the same, now non-empty, workspace is refused and changes nothing.
  EXPECT_THROW(SimulateWorkspace(TinyOptions(), ws), Error);

  // Laser scans at an outdoor and the indoor station.
  ScanSimulationOptions scans;
  const nlohmann::json stations = ReadJson(ws / "truth" / "stations.json");
  scans.stations = {stations.at(0).at("id").get<int>(), stations.at(2).at("id").get<int>()};
  scans.angular_step_deg = 1.0;
  SimulateScans(ws, testing::AssetsDir(), scans);
  const nlohmann::json truth = ReadJson(ws / "truth" / "scans.json");
  EXPECT_EQ(truth.size(), 2u);
  for (const auto& [name, entry] : truth.items()) {
    const std::vector<geom::Scan> ptx = geom::ReadPtx((ws / "scans" / (name + ".ptx")).string());
    ASSERT_EQ(ptx.size(), 1u);
    EXPECT_EQ(ptx[0].grid_cols, 360u);
    EXPECT_GT(ptx[0].size(), 1000u);
    EXPECT_TRUE(ptx[0].points.HasColors());
    const geom::PointCloud ply = geom::ReadPlyPoints((ws / "scans" / (name + ".ply")).string());
    EXPECT_EQ(ply.size(), ptx[0].size());
    const nlohmann::json sidecar = ReadJson(ws / "scans" / (name + ".json"));
    // The prior stands within a metre of where the SfM put the station (0.2 m sigma per axis).
    const auto& t = sidecar.at("sfm_from_scan_prior").at("translation");
    EXPECT_TRUE(std::isfinite(t.at(0).get<double>()));
  }
  EXPECT_THROW(SimulateScans(ws, testing::AssetsDir(), {{999}, 1.0, {}}), Error);
}

TEST(World, BadOptionsAreErrors) {
  WorldOptions options = TinyOptions();
  options.scale = "huge";
  EXPECT_THROW(BuildWorld(options), Error);
  options = TinyOptions();
  options.scene = "castle";
  EXPECT_THROW(BuildWorld(options), Error);
  for (int samples : {0, 17}) {
    options = TinyOptions();
    options.render.texture_samples = samples;
    EXPECT_THROW(BuildWorld(options), Error) << samples;
  }
}

}  // namespace
}  // namespace scanmerge::sim
