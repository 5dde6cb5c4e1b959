#include "pipeline/synth_stage.h"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <functional>
#include <limits>
#include <random>
#include <set>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "geom/colmap_io.h"
#include "geom/error.h"
#include "geom/ply.h"
#include "geom/ptx.h"
#include "pipeline/json_io.h"
#include "pipeline/synth_meta.h"
#include "render/camera_rays.h"
#include "render/cpu_splatter.h"
#include "render/cube_map.h"
#include "render/image_diff.h"
#include "render/image_io.h"
#include "render/ray_caster.h"
#include "test_util.h"

namespace scanmerge::pipeline {
namespace {

namespace fs = std::filesystem;
using scanmerge::testing::ScopedTempDir;
using scanmerge::testing::WriteText;

constexpr float kInf = std::numeric_limits<float>::infinity();

// cam_from_world of a camera at `centre` looking at `target`, image up towards +Z (or +Y when
// looking straight down).
geom::Rigid3 LookAt(const Eigen::Vector3d& centre, const Eigen::Vector3d& target) {
  const Eigen::Vector3d z = (target - centre).normalized();
  const Eigen::Vector3d up =
      std::abs(z.z()) > 0.999 ? Eigen::Vector3d::UnitY() : Eigen::Vector3d::UnitZ();
  const Eigen::Vector3d x = z.cross(up).normalized();
  const Eigen::Vector3d y = z.cross(x);
  Eigen::Matrix3d rotation;
  rotation << x.transpose(), y.transpose(), z.transpose();
  return geom::Rigid3(Eigen::Quaterniond(rotation), -rotation * centre);
}

void AddImage(geom::Reconstruction* model, uint32_t id, uint32_t camera_id, const std::string& name,
              const geom::Rigid3& cam_from_world) {
  geom::Image image;
  image.image_id = id;
  image.camera_id = camera_id;
  image.name = name;
  image.cam_from_world = cam_from_world;
  model->images.Add(id, image);
}

// Camera 1: ground, 96 x 64 (so faces default to 64 px); camera 2: aerial, 120 x 90.
geom::Reconstruction GroundAndAerialModel() {
  geom::Reconstruction model;
  model.cameras.Add(1, geom::Camera::Pinhole(1, 96, 64, 60, 60, 48, 32));
  model.cameras.Add(2, geom::Camera::Pinhole(2, 120, 90, 100, 100, 60, 45));
  AddImage(&model, 1, 1, "ground_0.png", LookAt({0, -3, 1.5}, {0, 0, 1.5}));
  AddImage(&model, 2, 1, "ground_1.png", LookAt({3, 0, 1.5}, {0, 0, 1.5}));
  AddImage(&model, 3, 2, "drone_0.png", LookAt({0, 0, 30}, {0, 0, 0}));
  return model;
}

void WriteScan(const fs::path& root, const std::string& name, const geom::PointCloud& cloud,
               const std::optional<geom::Rigid3>& prior, bool indoor = false) {
  fs::create_directories(root / "scans");
  geom::WritePly((root / "scans" / (name + ".ply")).string(), cloud);
  nlohmann::json sidecar = {{"format", "scanmerge-scan-1"}, {"name", name}, {"indoor", indoor}};
  if (prior) sidecar["sfm_from_scan_prior"] = RigidToJson(*prior);
  WriteJsonFile(root / "scans" / (name + ".json"), sidecar);
}

void WriteModel(const fs::path& root, const geom::Reconstruction& model) {
  geom::WriteColmapText(model, (root / "sparse").string());
}

// One point 5 m out along each axis of the scan frame, in the order +X, -X, +Y, -Y, +Z, -Z (the
// cube face order), each with its own colour.
geom::PointCloud AxisPoints() {
  geom::PointCloud cloud;
  const Eigen::Vector3f axes[] = {{5, 0, 0},  {-5, 0, 0}, {0, 5, 0},
                                  {0, -5, 0}, {0, 0, 5},  {0, 0, -5}};
  for (int i = 0; i < 6; ++i) {
    cloud.xyz.push_back(axes[i]);
    cloud.rgb.push_back({uint8_t(40 * i + 10), uint8_t(250 - 30 * i), uint8_t(7 * i)});
  }
  return cloud;
}

int64_t PixelsWithinRadius(int size, int cx, int cy, double radius) {
  int64_t n = 0;
  for (int y = 0; y < size; ++y) {
    for (int x = 0; x < size; ++x) {
      n += (x - cx) * (x - cx) + (y - cy) * (y - cy) <= radius * radius;
    }
  }
  return n;
}

// Known answer through the whole stage: each axis point lands at the centre pixel (32, 32) of its
// own face and nowhere else, with its depth (exactly 5), index and colour; hole filling spreads it
// over the pixels within the radius, and the mask keeps it the only real pixel.
TEST(SynthStageTest, AxisPointsLandAtTheirFaceCentres) {
  ScopedTempDir dir;
  WriteModel(dir.path(), GroundAndAerialModel());
  WriteScan(dir.path(), "scan_a", AxisPoints(), std::nullopt);
  SynthOptions options;
  options.backend = render::SplatBackend::kCpu;
  const SynthSummary summary = RunSynth(Workspace(dir.path()), options);
  EXPECT_EQ(summary.outcome, StageOutcome::kRan);
  EXPECT_EQ(summary.face_size, 64);  // the ground camera's height
  EXPECT_EQ(summary.backend, "cpu");

  const fs::path folder = dir.path() / "synth" / "scan_a";
  const SynthMeta meta = ReadSynthMeta(folder / "meta.json");
  EXPECT_EQ(meta.scan, "scan_a");
  EXPECT_EQ(meta.points, 6);
  ASSERT_EQ(meta.views.size(), 6u);  // no prior: no aerial view
  ASSERT_EQ(meta.notes.size(), 1u);
  EXPECT_NE(meta.notes[0].find("no sfm_from_scan_prior"), std::string::npos);
  const int64_t filled = PixelsWithinRadius(64, 32, 32, options.hole_fill_radius) - 1;
  for (int f = 0; f < 6; ++f) {
    const render::CubeFace face = render::kCubeFaces[f];
    const SynthView& view = meta.views[f];
    EXPECT_EQ(view.name, "face_" + std::string(render::CubeFaceName(face)));
    EXPECT_EQ(view.kind, SynthViewKind::kCube);
    EXPECT_FALSE(view.image.has_value());
    EXPECT_EQ(view.camera.width, 64u);
    EXPECT_EQ(view.camera.FocalX(), 32.0);
    EXPECT_LT(
        (view.cam_from_scan.rotation.toRotationMatrix() - render::CubeFaceRotation(face)).norm(),
        1e-12);
    EXPECT_EQ(view.covered, 1);
    EXPECT_EQ(view.filled, filled);
    const render::SplatOutput images = LoadSynthView(folder, meta, view);
    EXPECT_EQ(images.index(32, 32), f) << view.name;
    EXPECT_EQ(images.depth(32, 32), 5.0f) << view.name;
    EXPECT_EQ(images.rgb(32, 32), AxisPoints().rgb[f]) << view.name;
    EXPECT_EQ(images.mask(32, 32), 1);
    // Filled from the one real pixel, marked filled; beyond the radius, empty.
    EXPECT_EQ(images.index(32 + 16, 32), f);
    EXPECT_EQ(images.depth(32, 32 - 16), 5.0f);
    EXPECT_EQ(images.mask(32 + 16, 32), 0);
    EXPECT_EQ(images.index(32 + 17, 32), -1);
    EXPECT_EQ(images.depth(0, 0), kInf);
  }
  // Run again: up to date, nothing done.
  EXPECT_EQ(RunSynth(Workspace(dir.path()), options).outcome, StageOutcome::kSkipped);
}

// A dense plane x = 2 fills the whole +X face: every pixel real at depth exactly 2, each holding
// the lowest-index point of those landing on it (the z tie rule), whatever the chunking.
TEST(SynthStageTest, PlaneDepthAndIndexAreExact) {
  ScopedTempDir dir;
  geom::PointCloud cloud;
  for (int i = 0; i <= 160; ++i) {
    for (int j = 0; j <= 160; ++j) {
      cloud.xyz.emplace_back(2.0f, -2.0f + 0.025f * j, -2.0f + 0.025f * i);
      cloud.rgb.push_back({uint8_t(i), uint8_t(j), 100});
    }
  }
  WriteScan(dir.path(), "plane", cloud, std::nullopt);
  ScanEntry entry = ListScans(Workspace(dir.path()))[0];
  render::CpuSplatter splatter;
  SynthOptions options;
  const SynthScanSummary one_chunk = SynthesizeScan(entry, geom::Reconstruction(), ImageRoles(), 64,
                                                    options, &splatter, "cpu", dir.path() / "a");
  options.chunk_points = 997;
  SynthesizeScan(entry, geom::Reconstruction(), ImageRoles(), 64, options, &splatter, "cpu",
                 dir.path() / "b");
  const SynthView& view = one_chunk.meta.views[0];
  EXPECT_EQ(view.covered, 64 * 64);
  const render::SplatOutput a = LoadSynthView(dir.path() / "a", one_chunk.meta, view);
  const render::SplatOutput b = LoadSynthView(dir.path() / "b", one_chunk.meta, view);
  EXPECT_EQ(a.index.pixels, b.index.pixels);
  EXPECT_EQ(a.rgb.pixels, b.rgb.pixels);

  // The lowest point index landing on each pixel, by brute force.
  const render::SplatProjection projection =
      render::SplatProjection::FromView(render::CubeMapViews(64)[0], 1e-3f);
  std::vector<int32_t> lowest(64 * 64, -1);
  for (size_t i = 0; i < cloud.size(); ++i) {
    int px, py;
    float z;
    ASSERT_TRUE(projection.Project(cloud.xyz[i], &px, &py, &z));
    int32_t& slot = lowest[py * 64 + px];
    if (slot < 0) slot = static_cast<int32_t>(i);
  }
  for (int y = 0; y < 64; ++y) {
    for (int x = 0; x < 64; ++x) {
      ASSERT_EQ(a.depth(x, y), 2.0f);
      ASSERT_EQ(a.index(x, y), lowest[y * 64 + x]) << x << ", " << y;
      ASSERT_EQ(a.rgb(x, y), cloud.rgb[a.index(x, y)]);
    }
  }
  // The other faces see the plane edge-on or not at all.
  EXPECT_EQ(one_chunk.meta.views[1].covered, 0);
}

// A PTX scan without colour is read the same way, grey from its 0..1 intensities.
TEST(SynthStageTest, PtxScanGreyFromIntensity) {
  ScopedTempDir dir;
  geom::Scan scan;
  scan.name = "scan_p";
  scan.points = AxisPoints();
  scan.points.rgb.clear();
  scan.points.intensity = {0.0f, 0.2f, 0.4f, 0.6f, 0.8f, 1.0f};
  fs::create_directories(dir.path() / "scans");
  geom::WritePtx((dir.path() / "scans" / "scan_p.ptx").string(), {scan});
  const ScanEntry entry = ListScans(Workspace(dir.path()))[0];
  render::CpuSplatter splatter;
  const SynthScanSummary summary = SynthesizeScan(entry, geom::Reconstruction(), ImageRoles(), 32,
                                                  SynthOptions(), &splatter, "cpu", dir.path());
  for (int f = 0; f < 6; ++f) {
    const render::SplatOutput images =
        LoadSynthView(dir.path(), summary.meta, summary.meta.views[f]);
    const uint8_t grey = static_cast<uint8_t>(std::lround(255.0 * scan.points.intensity[f]));
    EXPECT_EQ(images.index(16, 16), f);
    EXPECT_EQ(images.rgb(16, 16), (geom::Rgb8{grey, grey, grey}));
  }
}

// Points sampled on a mesh and splatted into an aerial view agree in depth with the ray caster
// rendering the mesh itself from the same pose, cam_from_scan = cam_from_sfm * sfm_from_scan_prior;
// a box on the ground makes the z-buffer matter.
TEST(SynthStageTest, AerialViewAgreesWithRayCaster) {
  ScopedTempDir dir;
  geom::Mesh mesh;
  auto quad = [&](Eigen::Vector3f a, Eigen::Vector3f b, Eigen::Vector3f c, Eigen::Vector3f d) {
    const int n = static_cast<int>(mesh.vertices.size());
    mesh.vertices.insert(mesh.vertices.end(), {a, b, c, d});
    mesh.triangles.emplace_back(n, n + 1, n + 2);
    mesh.triangles.emplace_back(n, n + 2, n + 3);
  };
  const float g = -1.5f;  // the ground, 1.5 m below the scanner
  quad({-10, -10, g}, {10, -10, g}, {10, 10, g}, {-10, 10, g});
  const float x0 = 2, x1 = 7, y0 = -1, y1 = 4, top = g + 4;
  quad({x0, y0, top}, {x1, y0, top}, {x1, y1, top}, {x0, y1, top});
  quad({x0, y0, g}, {x1, y0, g}, {x1, y0, top}, {x0, y0, top});
  quad({x1, y0, g}, {x1, y1, g}, {x1, y1, top}, {x1, y0, top});
  quad({x1, y1, g}, {x0, y1, g}, {x0, y1, top}, {x1, y1, top});
  quad({x0, y1, g}, {x0, y0, g}, {x0, y0, top}, {x0, y1, top});

  std::mt19937 rng(7);
  std::uniform_real_distribution<float> unit(0.0f, 1.0f);
  geom::PointCloud cloud;
  for (size_t f = 0; f < mesh.NumFaces(); ++f) {
    const Eigen::Vector3i t = mesh.triangles[f];
    const int n = static_cast<int>(std::ceil(mesh.FaceArea(f) * 200.0));
    for (int k = 0; k < n; ++k) {
      float u = unit(rng), v = unit(rng);
      if (u + v > 1.0f) {
        u = 1.0f - u;
        v = 1.0f - v;
      }
      cloud.xyz.push_back((1 - u - v) * mesh.vertices[t[0]] + u * mesh.vertices[t[1]] +
                          v * mesh.vertices[t[2]]);
      cloud.rgb.push_back({200, 180, 160});
    }
  }
  const geom::Rigid3 sfm_from_scan(
      Eigen::Quaterniond(Eigen::AngleAxisd(0.7, Eigen::Vector3d::UnitZ())), {10.0, -4.0, 1.5});
  WriteScan(dir.path(), "scan_box", cloud, sfm_from_scan);
  geom::Reconstruction model;
  model.cameras.Add(2, geom::Camera::Pinhole(2, 120, 90, 100, 100, 60, 45));
  const Eigen::Vector3d target = sfm_from_scan * Eigen::Vector3d(3, 1, -1.5);
  AddImage(&model, 5, 2, "drone.png", LookAt(target + Eigen::Vector3d(8, -6, 28), target));
  ImageRoles roles;
  roles.aerial = {5};
  SynthOptions options;
  options.num_aerial = 1;
  render::CpuSplatter splatter;
  const SynthScanSummary summary =
      SynthesizeScan(ListScans(Workspace(dir.path()))[0], model, roles, 16, options, &splatter,
                     "cpu", dir.path() / "out");
  ASSERT_EQ(summary.meta.views.size(), 7u);
  const SynthView& view = summary.meta.views[6];
  EXPECT_EQ(view.name, "aerial_0");
  EXPECT_EQ(view.image, "drone.png");
  const geom::Rigid3 expected = model.images.Find(5)->cam_from_world * sfm_from_scan;
  EXPECT_LT((view.cam_from_scan.ToMatrix4() - expected.ToMatrix4()).norm(), 1e-12);
  const render::SplatOutput splat = LoadSynthView(dir.path() / "out", summary.meta, view);
  // Real pixels only: filling spreads the ground's colour and depth beyond its edges.
  render::Image<float> real_depth = splat.depth;
  for (size_t i = 0; i < real_depth.size(); ++i) {
    if (!splat.mask.pixels[i]) real_depth.pixels[i] = kInf;
  }

  const render::RayCaster caster(std::span<const geom::Mesh>(&mesh, 1));
  const render::CameraImages cast = render::CastCamera(caster, view.camera, view.cam_from_scan);
  // The splatted point of a pixel lies anywhere in its footprint (~0.3 m here): on the tilted
  // ground that changes the depth by ~0.1 m. Where the surface is steep in the image (the box's
  // walls, its outline) a pixel may hold any depth of its footprint, so those pixels, the ones
  // whose ray-cast neighbours differ by more than 0.2 m, are not compared.
  const render::ImageDiffSummary diff = render::DiffDepthImages(real_depth, cast.depth, 0.25);
  SCOPED_TRACE(diff.ToString());
  EXPECT_LT(diff.hit_miss_fraction, 0.03);
  int64_t smooth = 0, disagree = 0;
  for (int y = 1; y + 1 < cast.depth.height; ++y) {
    for (int x = 1; x + 1 < cast.depth.width; ++x) {
      const float z = cast.depth(x, y);
      if (!std::isfinite(z) || !std::isfinite(real_depth(x, y))) continue;
      bool flat = true;
      for (int dy = -1; dy <= 1; ++dy) {
        for (int dx = -1; dx <= 1; ++dx) flat &= std::abs(cast.depth(x + dx, y + dy) - z) < 0.2f;
      }
      if (!flat) continue;
      ++smooth;
      disagree += std::abs(real_depth(x, y) - z) > 0.15f;
    }
  }
  EXPECT_GT(smooth, 3000);
  EXPECT_LE(disagree, smooth / 100) << disagree << " of " << smooth;
  // The roof of the box won over the ground under it.
  int64_t roof = 0;
  for (size_t i = 0; i < splat.depth.size(); ++i) {
    roof += splat.mask.pixels[i] &&
            std::abs(splat.depth.pixels[i] - cast.depth.pixels[i]) < 0.25f &&
            cloud.xyz[splat.index.pixels[i]].z() > top - 1e-3f;
  }
  EXPECT_GT(roof, 100);
}

// Five near-copies of one nadir image and four oblique images from the four sides: the selection
// takes one nadir image and the four oblique ones, not the copies; an image looking away and one
// far off are never candidates.
TEST(SynthStageTest, AerialSelectionSpreads) {
  std::vector<Eigen::Vector3f> sample;
  for (int i = -10; i <= 10; ++i) {
    for (int j = -10; j <= 10; ++j) sample.emplace_back(i, j, 0.0f);
  }
  geom::Reconstruction model;
  model.cameras.Add(1, geom::Camera::Pinhole(1, 100, 100, 100, 100, 50, 50));
  for (uint32_t id = 1; id <= 5; ++id) {
    AddImage(&model, id, 1, "nadir_" + std::to_string(id),
             LookAt({0.1 * id, 0, 40}, {0.1 * id, 0, 0}));
  }
  const Eigen::Vector3d sides[] = {{25, 0, 30}, {-25, 0, 30}, {0, 25, 30}, {0, -25, 30}};
  // The oblique images see less of the scan than the nadir ones.
  model.cameras.Add(2, geom::Camera::Pinhole(2, 100, 100, 200, 200, 50, 50));
  for (uint32_t k = 0; k < 4; ++k) {
    AddImage(&model, 6 + k, 2, "oblique_" + std::to_string(k), LookAt(sides[k], {0, 0, 0}));
  }
  AddImage(&model, 10, 1, "away", LookAt({0, 0, 40}, {0, 0, 80}));
  AddImage(&model, 11, 1, "far", LookAt({1000, 0, 40}, {1000, 0, 0}));
  const std::vector<uint32_t> ids = {1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11};
  SynthOptions options;
  const AerialSelection selection = SelectAerialImages(model, ids, sample, geom::Rigid3(), options);
  EXPECT_EQ(selection.candidates, 9);
  EXPECT_DOUBLE_EQ(selection.best_coverage, 1.0);
  ASSERT_EQ(selection.chosen.size(), 5u);
  EXPECT_EQ(selection.chosen[0].image_id, 1u);  // the most coverage, lowest id
  std::set<uint32_t> chosen;
  for (const AerialCandidate& c : selection.chosen) chosen.insert(c.image_id);
  EXPECT_EQ(chosen, (std::set<uint32_t>{1, 6, 7, 8, 9}));
  // Coverage alone would take the copies: they do cover more.
  for (const AerialCandidate& c : selection.chosen) {
    if (c.image_id >= 6) {
      EXPECT_LT(c.coverage, 1.0);
      EXPECT_GE(c.coverage, options.min_aerial_coverage);
    }
  }

  // Placed 1 km away from everything, the scan has no candidate.
  const AerialSelection far = SelectAerialImages(
      model, ids, sample, geom::Rigid3(Eigen::Quaterniond::Identity(), {-3000, 0, 0}), options);
  EXPECT_EQ(far.candidates, 0);
  EXPECT_TRUE(far.chosen.empty());
  EXPECT_EQ(far.best_coverage, 0.0);
}

TEST(SynthStageTest, ClassifiesImagesByHeightOrPrefix) {
  const geom::Reconstruction model = GroundAndAerialModel();
  std::vector<ScanEntry> scans(2);
  scans[0].sfm_from_scan_prior = geom::Rigid3(
      Eigen::Quaterniond(Eigen::AngleAxisd(1.0, Eigen::Vector3d::UnitZ())), {0.0, 0.0, 1.5});
  scans[1].sfm_from_scan_prior = geom::Rigid3(Eigen::Quaterniond::Identity(), {5.0, 5.0, 2.0});
  SynthOptions options;
  ImageRoles roles = ClassifyImages(model, scans, options);
  EXPECT_EQ(roles.aerial, (std::vector<uint32_t>{3}));
  EXPECT_EQ(roles.ground, (std::vector<uint32_t>{1, 2}));
  EXPECT_EQ(GroundImageHeight(model, roles, "sparse"), 64);

  options.aerial_min_height = 50.0;  // the drone at 30 m is below it
  EXPECT_TRUE(ClassifyImages(model, scans, options).aerial.empty());

  options.aerial_prefix = "ground_1";
  roles = ClassifyImages(model, scans, options);
  EXPECT_EQ(roles.aerial, (std::vector<uint32_t>{2}));

  // No prior, no prefix: all ground.
  EXPECT_TRUE(ClassifyImages(model, std::vector<ScanEntry>(1), SynthOptions()).aerial.empty());

  roles.ground.clear();
  EXPECT_THROW(GroundImageHeight(model, roles, "sparse"), Error);
}

std::string ErrorFile(const std::function<void()>& fn) {
  try {
    fn();
  } catch (const Error& e) {
    return e.file();
  }
  return "(no error)";
}

TEST(SynthStageTest, BadInput) {
  ScopedTempDir dir;
  const fs::path root = dir.path();
  const Workspace workspace(root);
  SynthOptions options;
  options.backend = render::SplatBackend::kCpu;
  auto run = [&] { RunSynth(workspace, options); };

  // Missing sparse/.
  WriteScan(root, "scan_a", AxisPoints(), std::nullopt);
  EXPECT_EQ(ErrorFile(run), (root / "sparse").string());
  WriteModel(root, GroundAndAerialModel());

  // A scan with no points.
  const std::string empty = (root / "scans" / "scan_b.ply").string();
  WriteText(empty,
            "ply\nformat binary_little_endian 1.0\nelement vertex 0\nproperty float x\n"
            "property float y\nproperty float z\nend_header\n");
  EXPECT_EQ(ErrorFile(run), empty);

  // A NaN coordinate.
  std::string bytes =
      "ply\nformat binary_little_endian 1.0\nelement vertex 2\nproperty float x\n"
      "property float y\nproperty float z\nend_header\n";
  const float xyz[6] = {1, 2, 3, 4, std::nanf(""), 6};
  bytes.append(reinterpret_cast<const char*>(xyz), sizeof(xyz));
  WriteText(empty, bytes);
  try {
    run();
    FAIL() << "no error for a NaN coordinate";
  } catch (const Error& e) {
    EXPECT_EQ(e.file(), empty);
    EXPECT_NE(std::string(e.what()).find("vertex 1"), std::string::npos) << e.what();
  }
  // Nothing partial was left behind.
  EXPECT_FALSE(fs::exists(root / "synth"));
  fs::remove(empty);

  // A scan 1 km from every aerial image: a note, no aerial view.
  const geom::Rigid3 far(Eigen::Quaterniond::Identity(), {1000.0, 0.0, 1.5});
  WriteScan(root, "scan_a", AxisPoints(), far);
  RunSynth(workspace, options);
  const SynthMeta meta = ReadSynthMeta(root / "synth" / "scan_a" / "meta.json");
  EXPECT_EQ(meta.views.size(), 6u);
  ASSERT_EQ(meta.notes.size(), 1u);
  EXPECT_NE(meta.notes[0].find("no aerial image covers the scan"), std::string::npos)
      << meta.notes[0];

  // An indoor scan gets no aerial view, and says why.
  WriteScan(root, "scan_a", AxisPoints(), geom::Rigid3(), /*indoor=*/true);
  RunSynth(workspace, options);
  const SynthMeta indoor = ReadSynthMeta(root / "synth" / "scan_a" / "meta.json");
  ASSERT_EQ(indoor.notes.size(), 1u);
  EXPECT_NE(indoor.notes[0].find("indoor"), std::string::npos);

  // Bad options.
  options.face_size = -1;
  EXPECT_THROW(run(), std::invalid_argument);
}

// Golden cube faces of a procedural room: checkered coloured walls, floor and ceiling sampled on a
// grid, the scanner off-centre. SCANMERGE_UPDATE_GOLDEN=1 rewrites the goldens.
TEST(SynthStageTest, RoomFacesMatchGoldens) {
  ScopedTempDir dir;
  geom::PointCloud cloud;
  const Eigen::Vector3f lo(-3.0f, -2.0f, -1.5f), hi(3.0f, 2.0f, 1.5f);
  const geom::Rgb8 palette[6] = {{200, 60, 60},  {60, 200, 60},  {60, 60, 200},
                                 {200, 200, 60}, {200, 60, 200}, {60, 200, 200}};
  const float step = 0.02f;
  for (int axis = 0; axis < 3; ++axis) {
    const int a = (axis + 1) % 3, b = (axis + 2) % 3;
    for (int side = 0; side < 2; ++side) {
      const int na = static_cast<int>((hi[a] - lo[a]) / step),
                nb = static_cast<int>((hi[b] - lo[b]) / step);
      for (int i = 0; i <= na; ++i) {
        for (int j = 0; j <= nb; ++j) {
          Eigen::Vector3f p;
          p[axis] = side ? hi[axis] : lo[axis];
          p[a] = lo[a] + step * i;
          p[b] = lo[b] + step * j;
          cloud.xyz.push_back(p - Eigen::Vector3f(0.4f, -0.3f, 0.2f));
          const bool dark = ((i / 10) + (j / 10)) % 2 == 0;
          geom::Rgb8 c = palette[2 * axis + side];
          if (dark) c = {uint8_t(c[0] / 2), uint8_t(c[1] / 2), uint8_t(c[2] / 2)};
          cloud.rgb.push_back(c);
        }
      }
    }
  }
  WriteScan(dir.path(), "room", cloud, std::nullopt);
  render::CpuSplatter splatter;
  const SynthScanSummary summary =
      SynthesizeScan(ListScans(Workspace(dir.path()))[0], geom::Reconstruction(), ImageRoles(), 64,
                     SynthOptions(), &splatter, "cpu", dir.path() / "out");
  const fs::path golden_dir = scanmerge::testing::AssetsDir() / "golden" / "synth";
  const bool update = std::getenv("SCANMERGE_UPDATE_GOLDEN") != nullptr;
  for (const SynthView& view : summary.meta.views) {
    const render::SplatOutput images = LoadSynthView(dir.path() / "out", summary.meta, view);
    const fs::path golden = golden_dir / ("room_" + view.name + ".png");
    if (update) {
      fs::create_directories(golden_dir);
      render::WriteImage(golden.string(), images.rgb);
      render::ImageTolerance tolerance;
      tolerance.kind = render::DiffKind::kColor;
      tolerance.pixel_threshold = 2;
      tolerance.max_failing_fraction = 0.002;
      tolerance.max_mae = 0.5;
      render::WriteTolerance(render::TolerancePathFor(golden), tolerance);
    }
    render::ImageDiffSummary diff;
    std::string why;
    EXPECT_TRUE(render::MatchesGolden(images.rgb, golden, &diff, &why))
        << view.name << ": " << why << " (" << diff.ToString() << ")";
    EXPECT_GT(view.covered, 64 * 64 * 9 / 10) << view.name;
  }
}

}  // namespace
}  // namespace scanmerge::pipeline
