#include "sim/sfm_simulator.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include <gtest/gtest.h>

#include "geom/colmap_io.h"
#include "render/ray_caster.h"
#include "sim/rigs.h"
#include "sim/scene.h"
#include "sim/sfm_error.h"
#include "sim/texture.h"
#include "sim/view_renderer.h"
#include "test_util.h"

namespace scanmerge::sim {
namespace {

using Eigen::Vector3d;

constexpr double kDeg = M_PI / 180.0;
constexpr double kWallArea = 4.0 * 3.0;  // m^2, each wall

// Two walls of the same size side by side, facing the cameras: brick (left) and plain plaster
// (right), with the temple's materials; five stations 6 m in front, three yaws each.
struct TwoWalls {
  Scene scene;
  std::unique_ptr<render::RayCaster> caster;
  std::unique_ptr<ViewRenderer> renderer;
  size_t brick_end = 0;    // faces [0, brick_end) are brick
  size_t plaster_end = 0;  // faces [brick_end, plaster_end) are plaster
  std::vector<CapturedView> views;
  std::vector<RenderedView> rendered;

  TwoWalls() {
    SceneBuilder builder(&scene);
    Material brick;
    brick.name = "brick";
    brick.kind = MaterialKind::kBrick;
    brick.base = {0.30f, 0.29f, 0.28f};
    brick.accent = {0.55f, 0.54f, 0.50f};
    brick.detail = {0.16f, 0.15f, 0.15f};
    brick.feature_size = 0.24f;
    brick.aspect = 0.25f;
    brick.contrast = 0.12f;
    brick.noise = 0.12f;
    brick.seed = 21;
    Material plaster;
    plaster.name = "plaster";
    plaster.kind = MaterialKind::kPlaster;
    plaster.base = {0.62f, 0.38f, 0.28f};
    plaster.accent = {0.56f, 0.34f, 0.26f};
    plaster.feature_size = 2.5f;
    plaster.aspect = 1.0f;
    plaster.contrast = 0.3f;
    plaster.noise = 0.004f;
    plaster.seed = 22;
    const int brick_id = builder.AddMaterial(brick);
    const int plaster_id = builder.AddMaterial(plaster);
    builder.AddPolygon({{-4.2, 0, 0}, {-0.2, 0, 0}, {-0.2, 0, 3}, {-4.2, 0, 3}}, Vector3d::UnitX(),
                       brick_id, 0);
    brick_end = scene.mesh.NumFaces();
    builder.AddPolygon({{0.2, 0, 0}, {4.2, 0, 0}, {4.2, 0, 3}, {0.2, 0, 3}}, Vector3d::UnitX(),
                       plaster_id, 0);
    plaster_end = scene.mesh.NumFaces();
    builder.Finish();
    caster = std::make_unique<render::RayCaster>(std::span<const geom::Mesh>(&scene.mesh, 1));
    renderer = std::make_unique<ViewRenderer>(scene, *caster);

    const geom::Camera camera = CameraFromLens(1, 480, 320, 35.0, 36.0);
    for (int s = 0; s < 5; ++s) {
      for (int k = 0; k < 3; ++k) {
        CapturedView view;
        char name[32];
        std::snprintf(name, sizeof(name), "g%d_y%d.png", s, k);
        view.name = name;
        view.camera = camera;
        view.station = s;
        view.cam_from_world = LookFromYawPitch(Vector3d(-4.0 + 2.0 * s, -6.0, 1.5),
                                               (90.0 + 25.0 * (k - 1)) * kDeg, 0.0);
        views.push_back(view);
        rendered.push_back(renderer->Render(view, 100 + views.size()));
      }
    }
  }

  bool IsBrick(int face) const { return face >= 0 && static_cast<size_t>(face) < brick_end; }
  bool IsPlaster(int face) const {
    return face >= 0 && static_cast<size_t>(face) >= brick_end &&
           static_cast<size_t>(face) < plaster_end;
  }
};

const TwoWalls& Walls() {
  static const TwoWalls walls;
  return walls;
}

SfmSimulatorOptions Options() {
  SfmSimulatorOptions options;
  options.max_features = 1000;  // keeps exhaustive matching quick
  options.threads = 1;
  return options;
}

// Drift off, verification with the true points, noise independent of the keypoint size, and the
// poses as given (no bundle adjustment), so that every point's error has a known bound.
SfmSimulatorOptions Truthful() {
  SfmSimulatorOptions options = Options();
  options.keep_wrong_matches = false;
  options.noise_scales_with_feature_size = false;
  options.bundle_adjust = false;
  return options;
}

const SfmError& NoDrift() {
  static const SfmError error = [] {
    SfmErrorOptions options;
    options.drift = false;
    return SfmError(options, Vector3d(0, -6, 1.5), 10.0, 5);
  }();
  return error;
}

SfmResult Simulate(const SfmSimulatorOptions& options, const SfmError& error) {
  const TwoWalls& walls = Walls();
  SfmSimulator simulator(options);
  for (size_t i = 0; i < walls.views.size(); ++i)
    simulator.AddImage(walls.views[i], walls.rendered[i]);
  EXPECT_EQ(simulator.NumImages(), walls.views.size());
  return simulator.Reconstruct(error);
}

const SfmResult& TruthfulResult() {
  static const SfmResult result = Simulate(Truthful(), NoDrift());
  return result;
}

TEST(SfmSimulator, ScenePremises) {
  const TwoWalls& walls = Walls();
  // The plaster is the low-texture material, the brick is not.
  EXPECT_EQ(walls.scene.face_labels[0] & kLowTexture, 0);
  EXPECT_NE(walls.scene.face_labels[walls.brick_end] & kLowTexture, 0);
  EXPECT_NEAR(walls.scene.mesh.FaceArea(0) + walls.scene.mesh.FaceArea(1), kWallArea, 1e-5);
}

TEST(SfmSimulator, WithoutDriftNoiseIsThePixelNoiseAndPointsAreTrue) {
  const SfmSimulatorOptions options = Truthful();
  const SfmResult& result = TruthfulResult();
  const SfmSummary& s = result.summary;
  EXPECT_EQ(s.num_images, 15);
  ASSERT_GT(s.num_points, 200u);
  ASSERT_EQ(result.truth.size(), s.num_points);
  EXPECT_GT(s.mean_track_length, 2.0);
  EXPECT_NEAR(s.noise_estimate, options.pixel_noise, 0.15 * options.pixel_noise);

  const geom::Sim3 world_from_sfm = NoDrift().sfm_from_world().Inverse();
  std::vector<double> errors;
  size_t i = 0;
  for (const geom::Point3D& point : result.model.points3D) {
    const SfmPointTruth& truth = result.truth[i++];
    ASSERT_EQ(truth.point3D_id, point.point3D_id);
    EXPECT_TRUE(truth.consistent) << point.point3D_id;
    EXPECT_TRUE(Walls().IsBrick(truth.face) || Walls().IsPlaster(truth.face)) << truth.face;
    EXPECT_NEAR(truth.world.y(), 0.0, 1e-4);  // on a wall
    const double e = (world_from_sfm * point.xyz - truth.world).norm();
    // Within five sigmas of what the track's geometry allows: the pixel noise seen from the
    // farthest camera, divided by the sine of the widest angle between the rays.
    double max_distance = 0.0, max_angle = 0.0;
    for (const geom::TrackElement& a : point.track) {
      const Vector3d ra = truth.world - Walls().views[a.image_id - 1].cam_from_world.Origin();
      max_distance = std::max(max_distance, ra.norm());
      for (const geom::TrackElement& b : point.track) {
        const Vector3d rb = truth.world - Walls().views[b.image_id - 1].cam_from_world.Origin();
        max_angle = std::max(
            max_angle, std::acos(std::clamp(ra.normalized().dot(rb.normalized()), -1.0, 1.0)));
      }
    }
    const double pixel_angle = options.pixel_noise / Walls().views[0].camera.FocalX();
    EXPECT_LT(e, 5.0 * pixel_angle * max_distance / std::sin(max_angle)) << point.point3D_id;
    errors.push_back(e);
  }
  std::sort(errors.begin(), errors.end());
  EXPECT_LT(errors[errors.size() / 2], 0.02);

  // Without the bundle adjustment the images keep their SfM poses, and every 2D point of a track is
  // where its truth projects, give or take the pixel noise.
  for (size_t k = 0; k < Walls().views.size(); ++k) {
    const geom::Image* image = result.model.images.Find(static_cast<uint32_t>(k + 1));
    ASSERT_NE(image, nullptr);
    EXPECT_EQ(image->name, Walls().views[k].name);
    const geom::Rigid3 expected = NoDrift().SfmPose(Walls().views[k].cam_from_world);
    EXPECT_LT(geom::AngleBetween(image->cam_from_world.rotation, expected.rotation), 1e-12);
    EXPECT_LT((image->cam_from_world.translation - expected.translation).norm(), 1e-9);
  }
  i = 0;
  for (const geom::Point3D& point : result.model.points3D) {
    const SfmPointTruth& truth = result.truth[i++];
    for (const geom::TrackElement& element : point.track) {
      const CapturedView& view = Walls().views[element.image_id - 1];
      const Eigen::Vector2d xy = view.camera.ImgFromCam(view.cam_from_world * truth.world);
      const geom::Image* image = result.model.images.Find(element.image_id);
      ASSERT_LT((image->points2D[element.point2D_idx].xy - xy).norm(), 6.0 * options.pixel_noise);
    }
  }
}

TEST(SfmSimulator, BundleAdjustmentFitsTheObservationsWithTheSameTracks) {
  SfmSimulatorOptions options = Options();
  options.bundle_adjust = false;
  const SfmResult before = Simulate(options, NoDrift());
  options.bundle_adjust = true;
  const SfmResult after = Simulate(options, NoDrift());
  ASSERT_EQ(after.model.points3D.size(), before.model.points3D.size());
  auto point = after.model.points3D.begin();
  for (const geom::Point3D& p : before.model.points3D) {
    ASSERT_EQ(point->point3D_id, p.point3D_id);
    EXPECT_EQ(point->track.size(), p.track.size());
    ++point;
  }
  // The optimum fits the noisy and wrong observations better than the poses they were made from,
  // by moving the poses within their priors (5 cm, 0.2 deg).
  EXPECT_LT(after.model.MeanReprojectionError(), before.model.MeanReprojectionError());
  double moved = 0.0;
  for (const geom::Image& image : after.model.images) {
    const geom::Image* given = before.model.images.Find(image.image_id);
    ASSERT_NE(given, nullptr);
    EXPECT_LT(geom::AngleBetween(image.cam_from_world.rotation, given->cam_from_world.rotation),
              0.5 * M_PI / 180);
    const double d = (image.cam_from_world.Origin() - given->cam_from_world.Origin()).norm();
    EXPECT_LT(d, 0.1);
    moved = std::max(moved, d);
  }
  EXPECT_GT(moved, 0.0);
}

TEST(SfmSimulator, PlainWallGetsFarFewerPointsThanBrick) {
  const SfmResult& result = TruthfulResult();
  size_t brick = 0, plaster = 0;
  for (const SfmPointTruth& truth : result.truth) {
    brick += Walls().IsBrick(truth.face);
    plaster += Walls().IsPlaster(truth.face);
  }
  const double brick_density = brick / kWallArea, plaster_density = plaster / kWallArea;
  RecordProperty("brick_points_per_m2", std::to_string(brick_density));
  RecordProperty("plaster_points_per_m2", std::to_string(plaster_density));
  EXPECT_GT(brick_density, 20.0);
  EXPECT_LT(plaster_density, 0.1 * brick_density);
}

TEST(SfmSimulator, ModelIsConsistentAndRoundTripsThroughColmapBinary) {
  const SfmResult& result = TruthfulResult();
  std::string why;
  ASSERT_TRUE(result.model.IsConsistent(&why)) << why;
  EXPECT_EQ(result.model.cameras.size(), 1u);  // one rig, one camera
  EXPECT_EQ(result.model.NumObservations(), result.summary.num_observations);

  testing::ScopedTempDir dir;
  const std::string first = dir.File("first"), second = dir.File("second");
  geom::WriteColmapBinary(result.model, first);
  const geom::Reconstruction read = geom::ReadColmapBinary(first);
  ASSERT_TRUE(read.IsConsistent(&why)) << why;
  ASSERT_EQ(read.points3D.size(), result.model.points3D.size());
  ASSERT_EQ(read.images.size(), result.model.images.size());
  auto a = result.model.points3D.begin();
  for (const geom::Point3D& b : read.points3D) {
    ASSERT_EQ(b.point3D_id, a->point3D_id);
    ASSERT_EQ(b.xyz, a->xyz);
    ASSERT_EQ(b.rgb, a->rgb);
    ASSERT_EQ(b.track.size(), a->track.size());
    ++a;
  }
  geom::WriteColmapBinary(read, second);
  for (const char* file : {"cameras.bin", "images.bin", "points3D.bin"}) {
    EXPECT_EQ(testing::ReadBytes(first + "/" + file), testing::ReadBytes(second + "/" + file))
        << file;
  }
}

TEST(SfmSimulator, WrongMatchesOnRepeatedBricksSurviveEpipolarVerification) {
  const SfmResult& truthful = TruthfulResult();
  EXPECT_GT(truthful.summary.num_verified, 1000u);
  EXPECT_EQ(truthful.summary.num_wrong_verified, 0u);

  SfmSimulatorOptions options = Truthful();
  options.keep_wrong_matches = true;
  const SfmResult result = Simulate(options, NoDrift());
  const SfmSummary& s = result.summary;
  RecordProperty("wrong_verified", std::to_string(s.num_wrong_verified));
  RecordProperty("verified", std::to_string(s.num_verified));
  EXPECT_GT(s.num_wrong_verified, 0u);
  EXPECT_LT(s.num_wrong_verified, s.num_verified / 2);
  EXPECT_GE(s.num_verified, truthful.summary.num_verified);
  const size_t inconsistent = std::count_if(result.truth.begin(), result.truth.end(),
                                            [](const SfmPointTruth& t) { return !t.consistent; });
  EXPECT_GT(inconsistent, 0u);
}

TEST(SfmSimulator, DeterministicAtAnyThreadCount) {
  SfmSimulatorOptions options = Options();
  const SfmErrorOptions error_options;  // drift on
  const SfmError error(error_options, Vector3d(0, -6, 1.5), 10.0, 6);
  const SfmResult one = Simulate(options, error);
  options.threads = 2;
  const SfmResult two = Simulate(options, error);
  ASSERT_GT(one.summary.num_points, 100u);
  testing::ScopedTempDir dir;
  geom::WriteColmapBinary(one.model, dir.File("one"));
  geom::WriteColmapBinary(two.model, dir.File("two"));
  for (const char* file : {"cameras.bin", "images.bin", "points3D.bin"}) {
    EXPECT_EQ(testing::ReadBytes(dir.File("one") + "/" + file),
              testing::ReadBytes(dir.File("two") + "/" + file))
        << file;
  }
  ASSERT_EQ(one.truth.size(), two.truth.size());
  for (size_t i = 0; i < one.truth.size(); ++i) {
    EXPECT_EQ(one.truth[i].world, two.truth[i].world);
    EXPECT_EQ(one.truth[i].consistent, two.truth[i].consistent);
  }
}

// Writes a model to a folder and returns its three files' bytes.
std::vector<std::string> ModelBytes(const geom::Reconstruction& model, const std::string& folder) {
  geom::WriteColmapBinary(model, folder);
  std::vector<std::string> bytes;
  for (const char* file : {"cameras.bin", "images.bin", "points3D.bin"})
    bytes.push_back(testing::ReadBytes(folder + "/" + file));
  return bytes;
}

TEST(SfmSimulator, ImagesSetFromThreadsInAnyOrderGiveTheSameModel) {
  const TwoWalls& walls = Walls();
  const SfmErrorOptions error_options;
  const SfmError error(error_options, Vector3d(0, -6, 1.5), 10.0, 6);
  const SfmResult in_order = Simulate(Options(), error);

  SfmSimulator simulator(Options());
  const size_t n = walls.views.size();
  simulator.ResizeImages(n);
  EXPECT_EQ(simulator.NumImages(), n);
  // Two threads, one on the even slots and one on the odd, both from the back.
  std::vector<std::thread> threads;
  for (size_t parity = 0; parity < 2; ++parity) {
    threads.emplace_back([&, parity] {
      for (size_t i = n; i-- > 0;) {
        if (i % 2 == parity) simulator.SetImage(i, walls.views[i], walls.rendered[i]);
      }
    });
  }
  for (std::thread& t : threads) t.join();
  const SfmResult in_parallel = simulator.Reconstruct(error);
  ASSERT_GT(in_order.summary.num_points, 100u);
  testing::ScopedTempDir dir;
  EXPECT_EQ(ModelBytes(in_order.model, dir.File("in_order")),
            ModelBytes(in_parallel.model, dir.File("in_parallel")));
  EXPECT_EQ(in_order.summary.num_verified, in_parallel.summary.num_verified);
}

TEST(SfmSimulator, SlotsMustBeInRangeAndFilled) {
  const TwoWalls& walls = Walls();
  SfmSimulator simulator(Options());
  simulator.ResizeImages(2);
  EXPECT_THROW(simulator.SetImage(2, walls.views[0], walls.rendered[0]), std::out_of_range);
  simulator.SetImage(1, walls.views[1], walls.rendered[1]);
  EXPECT_THROW(simulator.Reconstruct(NoDrift()), std::logic_error);  // slot 0 never set
  simulator.SetImage(0, walls.views[0], walls.rendered[0]);
  EXPECT_EQ(simulator.Reconstruct(NoDrift()).summary.num_images, 2);
}

TEST(SfmSimulator, RejectsBadOptions) {
  SfmSimulatorOptions options;
  options.ratio = 1.5;
  EXPECT_THROW(SfmSimulator{options}, std::invalid_argument);
  options = {};
  options.pixel_noise = -0.1;
  EXPECT_THROW(SfmSimulator{options}, std::invalid_argument);
  options = {};
  options.min_pair_inliers = -1;
  EXPECT_THROW(SfmSimulator{options}, std::invalid_argument);
}

}  // namespace
}  // namespace scanmerge::sim
