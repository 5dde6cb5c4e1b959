#include "sim/view_renderer.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <memory>
#include <thread>
#include <vector>

#include <gtest/gtest.h>

#include "render/camera_rays.h"
#include "render/ray_caster.h"
#include "sim/rigs.h"
#include "sim/scene.h"
#include "sim/texture.h"

namespace scanmerge::sim {
namespace {

using Eigen::Vector3d;
using Eigen::Vector3f;

constexpr float kInf = std::numeric_limits<float>::infinity();

// A scene and its caster, built once the primitives are in.
struct World {
  Scene scene;
  std::unique_ptr<render::RayCaster> caster;

  void Commit(int threads = 1) {
    SceneBuilder(&scene).Finish();
    render::RayCasterOptions options;
    options.threads = threads;
    caster =
        std::make_unique<render::RayCaster>(std::span<const geom::Mesh>(&scene.mesh, 1), options);
  }
};

Material Uniform(float albedo) {
  Material m;
  m.name = "uniform";
  m.kind = MaterialKind::kUniform;
  m.base = Rgb::Constant(albedo);
  return m;
}

ViewRenderOptions Noiseless() {
  ViewRenderOptions options;
  options.shot_noise = 0.0f;
  options.read_noise = 0.0f;
  return options;
}

CapturedView View(int width, int height, double focal_px, const geom::Rigid3& cam_from_world) {
  CapturedView view;
  view.name = "test.png";
  view.camera =
      geom::Camera::Pinhole(1, width, height, focal_px, focal_px, 0.5 * width, 0.5 * height);
  view.cam_from_world = cam_from_world;
  return view;
}

// The world-frame ray through the centre of pixel (x, y), scaled so that its camera-frame z is 1:
// the hit's z-depth is then its parameter t.
Vector3d PixelRay(const CapturedView& view, int x, int y) {
  const Eigen::Vector2d n = view.camera.CamFromImg(Eigen::Vector2d(x + 0.5, y + 0.5));
  return view.cam_from_world.rotation.conjugate() * Vector3d(n.x(), n.y(), 1.0);
}

// sRGB 8-bit back to linear (the inverse of ViewRenderer::ToSrgb8 up to quantization).
double Linear(uint8_t value) {
  const double s = value / 255.0;
  return s <= 0.04045 ? s / 12.92 : std::pow((s + 0.055) / 1.055, 2.4);
}

// Equal up to one grey level: the expected colour is computed in another order of float operations.
void ExpectRgbNear(const geom::Rgb8& actual, const geom::Rgb8& expected) {
  for (int c = 0; c < 3; ++c) EXPECT_NEAR(actual[c], expected[c], 1) << "channel " << c;
}

TEST(ViewRenderer, PlaneDepthIsTheZDepthAtEveryPixel) {
  World world;
  SceneBuilder builder(&world.scene);
  const int white = builder.AddMaterial(Uniform(0.5f));
  // The plane x + z = 1 (tilted 45 degrees), big enough to fill the view.
  const Vector3d n = Vector3d(1, 0, 1).normalized();
  builder.AddPolygon({{-40, -40, 41}, {41, -40, -40}, {41, 40, -40}, {-40, 40, 41}},
                     Vector3d::UnitY(), white, 0);
  world.Commit();
  ViewRenderer renderer(world.scene, *world.caster, Noiseless());

  // Looking at the plane obliquely: depth changes by up to 6 mm per pixel, so half a pixel of
  // convention error is about 50 times the tolerance.
  const CapturedView view =
      View(64, 48, 50.0, geom::LookAt(Vector3d(-2, 0.3, -1), Vector3d(1, 0.5, 0)));
  const RenderedView out = renderer.Render(view, 1);
  ASSERT_EQ(out.depth.width, 64);
  ASSERT_EQ(out.depth.height, 48);
  ASSERT_EQ(out.rgb.width, 64);
  ASSERT_EQ(out.rgb.height, 48);
  ASSERT_EQ(out.face_id.width, 64);
  ASSERT_EQ(out.face_id.height, 48);
  const Vector3d centre = view.cam_from_world.Origin();
  double max_slope = 0.0;
  for (int y = 0; y < 48; ++y) {
    for (int x = 0; x < 64; ++x) {
      const Vector3d ray = PixelRay(view, x, y);
      const double expected = (1.0 / std::sqrt(2.0) - n.dot(centre)) / n.dot(ray);
      ASSERT_NEAR(out.depth(x, y), expected, 2e-5 * expected) << x << " " << y;
      ASSERT_GE(out.face_id(x, y), 0);
      ASSERT_LT(out.face_id(x, y), 2);
      if (x > 0)
        max_slope = std::max(max_slope, double{std::abs(out.depth(x, y) - out.depth(x - 1, y))});
    }
  }
  EXPECT_GT(max_slope, 0.005);  // the plane is seen at a slant indeed

  // Facing it squarely from 3 m: 3 m everywhere.
  const Vector3d foot = n / std::sqrt(2.0);
  const CapturedView front = View(40, 30, 30.0, geom::LookAt(foot - 3.0 * n, foot));
  const RenderedView square = renderer.Render(front, 1);
  for (float depth : square.depth.pixels) ASSERT_NEAR(depth, 3.0f, 3e-5f);
}

TEST(ViewRenderer, UnitSphereDepthAndMisses) {
  World world;
  SceneBuilder builder(&world.scene);
  const int white = builder.AddMaterial(Uniform(0.5f));
  Ellipsoid sphere;
  sphere.center = Vector3d(1, 2, 3);
  sphere.subdivisions = 5;  // facets sag at most 3e-4 inside the unit sphere
  builder.AddEllipsoid(sphere, white, 0);
  world.Commit();
  ViewRenderer renderer(world.scene, *world.caster, Noiseless());

  const double d = 4.0;
  // Odd size: the centre pixel's ray is the optical axis, through the sphere's centre.
  const Vector3d eye = sphere.center + d * Vector3d(0.48, -0.6, 0.64);
  const CapturedView view = View(101, 101, 100.0, geom::LookAt(eye, sphere.center));
  const RenderedView out = renderer.Render(view, 1);
  EXPECT_GE(out.depth(50, 50), d - 1.0 - 1e-5);
  EXPECT_LE(out.depth(50, 50), d - 1.0 + 5e-4);

  const Rgb sky_centre = renderer.Sky(PixelRay(view, 0, 0).normalized().cast<float>());
  int hits = 0, misses = 0;
  for (int y = 0; y < 101; ++y) {
    for (int x = 0; x < 101; ++x) {
      const Vector3d ray = PixelRay(view, x, y);
      const Vector3d u = ray.normalized();
      // Distance of the ray from the centre, and the z-depth of the true sphere's first hit.
      const Vector3d to_centre = sphere.center - eye;
      const double along = to_centre.dot(u);
      const double miss_distance = (to_centre - along * u).norm();
      if (miss_distance < 0.97) {
        const double t = along - std::sqrt(1.0 - miss_distance * miss_distance);
        const double z = t / ray.norm();
        const double cos_incidence = std::sqrt(1.0 - miss_distance * miss_distance);
        ASSERT_GE(out.depth(x, y), z - 1e-5) << x << " " << y;
        ASSERT_LE(out.depth(x, y), z + 5e-4 / cos_incidence) << x << " " << y;
        ASSERT_GE(out.face_id(x, y), 0);
        ++hits;
      } else if (miss_distance > 1.0) {
        ASSERT_EQ(out.depth(x, y), kInf) << x << " " << y;
        ASSERT_EQ(out.face_id(x, y), -1) << x << " " << y;
        ++misses;
      }
    }
  }
  EXPECT_GT(hits, 1800);  // about pi 25^2
  EXPECT_GT(misses, 5000);
  // A miss shows the sky.
  EXPECT_EQ(out.rgb(0, 0), ViewRenderer::ToSrgb8(renderer.Exposure(false) * sky_centre));
}

// A wall of 8 x 6 quads (two triangles each) seen at a slant.
struct FacetedWall {
  World world;
  CapturedView view =
      View(160, 120, 150.0, geom::LookAt(Vector3d(-1.5, -4.0, 2.0), Vector3d(0.5, 0.0, 1.4)));

  FacetedWall() {
    SceneBuilder builder(&world.scene);
    const int grey = builder.AddMaterial(Uniform(0.4f));
    for (int j = 0; j < 6; ++j) {
      for (int i = 0; i < 8; ++i) {
        const double x0 = -2.0 + 0.5 * i, z0 = 0.5 * j;
        builder.AddPolygon(
            {{x0, 0, z0}, {x0 + 0.5, 0, z0}, {x0 + 0.5, 0, z0 + 0.5}, {x0, 0, z0 + 0.5}},
            Vector3d::UnitX(), grey, 0);
      }
    }
  }
};

TEST(ViewRenderer, FaceIdsAreTheFacesTheRaysHit) {
  FacetedWall wall;
  wall.world.Commit();
  const Scene& scene = wall.world.scene;
  ASSERT_EQ(scene.mesh.NumFaces(), 96u);
  ViewRenderer renderer(scene, *wall.world.caster, Noiseless());
  const RenderedView out = renderer.Render(wall.view, 1);
  const Vector3d centre = wall.view.cam_from_world.Origin();
  int seen = 0;
  for (int y = 0; y < 120; ++y) {
    for (int x = 0; x < 160; ++x) {
      const int face = out.face_id(x, y);
      if (face < 0) continue;
      ++seen;
      // The pixel centre's ray meets that very triangle (barycentrics within rounding of [0, 1]).
      const Eigen::Vector3i& t = scene.mesh.triangles[face];
      const Vector3d a = scene.mesh.vertices[t[0]].cast<double>();
      const Vector3d e1 = scene.mesh.vertices[t[1]].cast<double>() - a;
      const Vector3d e2 = scene.mesh.vertices[t[2]].cast<double>() - a;
      const Vector3d ray = PixelRay(wall.view, x, y);
      Eigen::Matrix3d m;
      m << -ray, e1, e2;
      const Vector3d tuv = m.colPivHouseholderQr().solve(centre - a);
      ASSERT_GT(tuv[1], -1e-4) << x << " " << y;
      ASSERT_GT(tuv[2], -1e-4) << x << " " << y;
      ASSERT_LT(tuv[1] + tuv[2], 1.0 + 1e-4) << x << " " << y;
      ASSERT_NEAR(out.depth(x, y), tuv[0], 1e-5 * tuv[0]) << x << " " << y;
    }
  }
  EXPECT_GT(seen, 160 * 120 / 4);
}

TEST(ViewRenderer, ProjectedPointLandsOnItsFace) {
  FacetedWall wall;
  wall.world.Commit();
  const Scene& scene = wall.world.scene;
  ViewRenderer renderer(scene, *wall.world.caster, Noiseless());
  const RenderedView out = renderer.Render(wall.view, 1);
  int checked = 0;
  for (size_t f = 0; f < scene.mesh.NumFaces(); ++f) {
    const Eigen::Vector3i& t = scene.mesh.triangles[f];
    for (const Eigen::Vector3d& bary :
         {Vector3d(0.6, 0.2, 0.2), Vector3d(0.2, 0.6, 0.2), Vector3d(0.2, 0.2, 0.6)}) {
      const Vector3d p = bary[0] * scene.mesh.vertices[t[0]].cast<double>() +
                         bary[1] * scene.mesh.vertices[t[1]].cast<double>() +
                         bary[2] * scene.mesh.vertices[t[2]].cast<double>();
      const Vector3d in_cam = wall.view.cam_from_world * p;
      ASSERT_GT(in_cam.z(), 0);
      const Eigen::Vector2d xy = wall.view.camera.ImgFromCam(in_cam);
      const int x = static_cast<int>(std::floor(xy.x())), y = static_cast<int>(std::floor(xy.y()));
      if (x < 0 || y < 0 || x >= 160 || y >= 120) continue;
      EXPECT_EQ(out.face_id(x, y), static_cast<int>(f)) << xy.transpose();
      EXPECT_NEAR(out.depth(x, y), in_cam.z(), 0.03);
      ++checked;
    }
  }
  EXPECT_GT(checked, 150);
}

// A grey floor with a floating slab that shades the origin from the sun.
struct ShadowScene {
  World world;
  int floor_faces = 0;

  ShadowScene() {
    SceneBuilder builder(&world.scene);
    const int grey = builder.AddMaterial(Uniform(0.4f));
    builder.AddPolygon({{-20, -20, 0}, {20, -20, 0}, {20, 20, 0}, {-20, 20, 0}}, Vector3d::UnitX(),
                       grey, 0);
    floor_faces = static_cast<int>(world.scene.mesh.NumFaces());
    // Sun along (0, -0.6, 0.8): a slab at height 3 throws its shadow 2.25 m towards +y.
    builder.AddBox(Box::Aligned(Vector3d(-1, -3.25, 2.9), Vector3d(1, -1.25, 3.0)), grey, 0);
    world.Commit();
  }
};

TEST(ViewRenderer, SunlitPlaneIsBrighterThanShadowedAndMatchesTheLightingModel) {
  ShadowScene s;
  const Lighting& light = s.world.scene.lighting;
  const CapturedView view =
      View(120, 90, 100.0, geom::LookAt(Vector3d(5, 2, 6), Vector3d(0, 2, 0)));
  ViewRenderer renderer(s.world.scene, *s.world.caster, Noiseless());
  const RenderedView out = renderer.Render(view, 1);
  auto pixel_of = [&](const Vector3d& p) {
    const Eigen::Vector2d xy = view.camera.ImgFromCam(view.cam_from_world * p);
    return Eigen::Vector2i(static_cast<int>(xy.x()), static_cast<int>(xy.y()));
  };
  const Eigen::Vector2i dark = pixel_of(Vector3d(0, 0, 0));
  const Eigen::Vector2i lit = pixel_of(Vector3d(0, 4, 0));
  ASSERT_LT(out.face_id(dark.x(), dark.y()), s.floor_faces);
  ASSERT_LT(out.face_id(lit.x(), lit.y()), s.floor_faces);

  // Known answers: albedo times (sky ambient of an upward face + the sun at incidence 0.8).
  const float exposure = renderer.Exposure(false);
  const Rgb ambient = light.sky_color * light.sky_intensity;
  const Rgb sun = light.sun_color * (light.sun_intensity * 0.8f);
  ExpectRgbNear(out.rgb(dark.x(), dark.y()), ViewRenderer::ToSrgb8(exposure * 0.4f * ambient));
  ExpectRgbNear(out.rgb(lit.x(), lit.y()),
                ViewRenderer::ToSrgb8(exposure * 0.4f * (ambient + sun)));
  for (int c = 0; c < 3; ++c)
    EXPECT_GT(out.rgb(lit.x(), lit.y())[c], out.rgb(dark.x(), dark.y())[c] + 40);

  // Without shadows the same spot is lit.
  ViewRenderOptions no_shadows = Noiseless();
  no_shadows.shadows = false;
  const RenderedView flat =
      ViewRenderer(s.world.scene, *s.world.caster, no_shadows).Render(view, 1);
  EXPECT_EQ(flat.rgb(dark.x(), dark.y()), out.rgb(lit.x(), lit.y()));
}

TEST(ViewRenderer, IndoorFacesAreDarkerAndTheIndoorExposureFollowsItsDefinition) {
  World world;
  SceneBuilder builder(&world.scene);
  const int grey = builder.AddMaterial(Uniform(0.3f));
  // Two walls side by side facing -y (the sun's side, incidence 0.6); the right one labelled
  // indoor.
  builder.AddPolygon({{-2, 0, 0}, {-2, 0, 2}, {-0.1, 0, 2}, {-0.1, 0, 0}}, Vector3d::UnitX(), grey,
                     0);
  const size_t outdoor_faces = world.scene.mesh.NumFaces();
  builder.AddPolygon({{0.1, 0, 0}, {0.1, 0, 2}, {2, 0, 2}, {2, 0, 0}}, Vector3d::UnitX(), grey,
                     kIndoor);
  // A wall facing +y, away from the sun: outdoors in shade.
  builder.AddPolygon({{-2, 6, 0}, {2, 6, 0}, {2, 6, 2}, {-2, 6, 2}}, Vector3d::UnitX(), grey, 0);
  world.Commit();
  const Lighting& light = world.scene.lighting;
  const ViewRenderOptions options = Noiseless();
  ViewRenderer renderer(world.scene, *world.caster, options);

  EXPECT_FLOAT_EQ(renderer.Exposure(false), options.outdoor_exposure);
  EXPECT_FLOAT_EQ(renderer.Exposure(true),
                  options.outdoor_exposure * options.indoor_brightness / light.interior_level);

  CapturedView view = View(120, 60, 60.0, geom::LookAt(Vector3d(0, -3, 1), Vector3d(0, 0, 1)));
  const RenderedView outdoor_camera = renderer.Render(view, 1);
  const Eigen::Vector2i left(30, 30), right(90, 30);
  ASSERT_LT(outdoor_camera.face_id(left.x(), left.y()), static_cast<int>(outdoor_faces));
  ASSERT_GE(outdoor_camera.face_id(right.x(), right.y()), static_cast<int>(outdoor_faces));
  // Same exposure: the indoor face gets only the ambient, dimmed by interior_level; the outdoor one
  // the ambient of a vertical face and the sun.
  const Rgb ambient = light.sky_color * (light.sky_intensity * (0.35f + 0.65f * 0.5f));
  const Rgb sun = light.sun_color * (light.sun_intensity * 0.6f);
  const float e = options.outdoor_exposure;
  ExpectRgbNear(outdoor_camera.rgb(left.x(), left.y()),
                ViewRenderer::ToSrgb8(e * 0.3f * (ambient + sun)));
  ExpectRgbNear(outdoor_camera.rgb(right.x(), right.y()),
                ViewRenderer::ToSrgb8(e * 0.3f * light.interior_level * ambient));
  for (int c = 0; c < 3; ++c) {
    EXPECT_LT(outdoor_camera.rgb(right.x(), right.y())[c],
              outdoor_camera.rgb(left.x(), left.y())[c]);
  }

  // The indoor camera's longer exposure brings the interior to indoor_brightness times an outdoor
  // face in shade at the outdoor exposure: still darker than the courtyard.
  view.indoor = true;
  const RenderedView indoor_camera = renderer.Render(view, 1);
  CapturedView back = View(120, 60, 60.0, geom::LookAt(Vector3d(0, 9, 1), Vector3d(0, 6, 1)));
  const RenderedView shade = renderer.Render(back, 1);
  ExpectRgbNear(
      indoor_camera.rgb(right.x(), right.y()),
      ViewRenderer::ToSrgb8(renderer.Exposure(true) * 0.3f * light.interior_level * ambient));
  ExpectRgbNear(shade.rgb(60, 30), ViewRenderer::ToSrgb8(e * 0.3f * ambient));
  for (int c = 0; c < 3; ++c) {
    const double inside = Linear(indoor_camera.rgb(right.x(), right.y())[c]);
    const double outside = Linear(shade.rgb(60, 30)[c]);
    EXPECT_NEAR(inside / outside, options.indoor_brightness, 0.03) << c;
  }
}

// A textured wall for the noise tests.
struct TexturedWall {
  World world;
  CapturedView view = View(96, 64, 80.0, geom::LookAt(Vector3d(0.3, -3, 1.2), Vector3d(0, 0, 1)));

  explicit TexturedWall(int threads = 1) {
    SceneBuilder builder(&world.scene);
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
    brick.seed = 5;
    const int m = builder.AddMaterial(brick);
    builder.AddPolygon({{-3, 0, 0}, {-3, 0, 3}, {3, 0, 3}, {3, 0, 0}}, Vector3d::UnitX(), m, 0);
    world.Commit(threads);
  }
};

TEST(ViewRenderer, SameSeedSameBytesOtherSeedOnlyNoise) {
  TexturedWall wall;
  ViewRenderer renderer(wall.world.scene, *wall.world.caster);
  const RenderedView a = renderer.Render(wall.view, 7);
  const RenderedView b = renderer.Render(wall.view, 7);
  const RenderedView c = renderer.Render(wall.view, 8);
  EXPECT_EQ(a.rgb.pixels, b.rgb.pixels);
  EXPECT_EQ(a.depth.pixels, c.depth.pixels);
  EXPECT_EQ(a.face_id.pixels, c.face_id.pixels);
  double sum = 0.0;
  int differ = 0, max_diff = 0;
  for (size_t i = 0; i < a.rgb.size(); ++i) {
    for (int k = 0; k < 3; ++k) {
      const int d = std::abs(a.rgb.pixels[i][k] - c.rgb.pixels[i][k]);
      sum += d;
      differ += d != 0;
      max_diff = std::max(max_diff, d);
    }
  }
  const double mean = sum / (3.0 * a.rgb.size());
  EXPECT_GT(differ, static_cast<int>(a.rgb.size()));  // most values move
  EXPECT_GT(mean, 0.5);
  EXPECT_LT(mean, 4.0);  // a grey level or two: noise, not a different picture
  EXPECT_LT(max_diff, 25);
}

TEST(ViewRenderer, NoiseHasTheDocumentedSigma) {
  World world;
  SceneBuilder builder(&world.scene);
  const int grey = builder.AddMaterial(Uniform(0.25f));
  builder.AddPolygon({{-20, -20, 0}, {20, -20, 0}, {20, 20, 0}, {-20, 20, 0}}, Vector3d::UnitX(),
                     grey, 0);
  world.Commit();
  const ViewRenderOptions options;
  ViewRenderer renderer(world.scene, *world.caster, options);
  const CapturedView view =
      View(200, 150, 150.0, geom::LookAt(Vector3d(0, 0, 5), Vector3d(0.01, 0, 0)));
  const RenderedView noisy = renderer.Render(view, 3);
  // Every pixel sees the same sunlit floor: one exposed value per channel.
  const Rgb value =
      renderer.Exposure(false) * renderer.Radiance(0, 0.3f, 0.3f, -Eigen::Vector3f::UnitZ(), false);
  for (int c = 0; c < 3; ++c) {
    const double signal = value[c];
    double sum = 0.0, sum2 = 0.0;
    for (size_t i = 0; i < noisy.rgb.size(); ++i) {
      ASSERT_EQ(noisy.face_id.pixels[i] >= 0 && noisy.face_id.pixels[i] < 2, true);
      const double r = Linear(noisy.rgb.pixels[i][c]) - signal;
      sum += r;
      sum2 += r * r;
    }
    const double n = static_cast<double>(noisy.rgb.size());
    const double sigma = std::sqrt(sum2 / n - (sum / n) * (sum / n));
    const double expected = std::sqrt(options.shot_noise * options.shot_noise * signal +
                                      options.read_noise * options.read_noise);
    EXPECT_NEAR(sigma, expected, 0.1 * expected) << c;
    EXPECT_NEAR(sum / n, 0.0, 0.1 * expected) << c;
  }
}

TEST(ViewRenderer, ThreadCountDoesNotChangeTheImage) {
  TexturedWall one(1), two(2);
  ASSERT_EQ(one.world.caster->threads(), 1);
  ASSERT_EQ(two.world.caster->threads(), 2);
  const RenderedView a = ViewRenderer(one.world.scene, *one.world.caster).Render(one.view, 11);
  const RenderedView b = ViewRenderer(two.world.scene, *two.world.caster).Render(two.view, 11);
  EXPECT_EQ(a.rgb.pixels, b.rgb.pixels);
  EXPECT_EQ(a.depth.pixels, b.depth.pixels);
  EXPECT_EQ(a.face_id.pixels, b.face_id.pixels);
}

TEST(ViewRenderer, ConcurrentRendersOfTwoCamerasAreTheSerialOnes) {
  TexturedWall wall;
  CapturedView wide = wall.view;
  wide.name = "wide.png";
  wide.camera = geom::Camera::Pinhole(2, 90, 60, 40.0, 40.0, 45.0, 30.0);
  const std::vector<CapturedView> views = {wall.view, wide, wall.view, wide};
  // Serial, each on a renderer of its own (nothing cached between them).
  std::vector<RenderedView> serial;
  for (size_t i = 0; i < views.size(); ++i)
    serial.push_back(ViewRenderer(wall.world.scene, *wall.world.caster).Render(views[i], 20 + i));
  // Concurrent, on one renderer whose cache of viewing directions the threads share.
  const ViewRenderer shared(wall.world.scene, *wall.world.caster);
  std::vector<RenderedView> concurrent(views.size());
  std::vector<std::thread> threads;
  for (size_t i = 0; i < views.size(); ++i)
    threads.emplace_back([&, i] { concurrent[i] = shared.Render(views[i], 20 + i); });
  for (std::thread& t : threads) t.join();
  for (size_t i = 0; i < views.size(); ++i) {
    EXPECT_EQ(serial[i].rgb.pixels, concurrent[i].rgb.pixels) << i;
    EXPECT_EQ(serial[i].depth.pixels, concurrent[i].depth.pixels) << i;
    EXPECT_EQ(serial[i].face_id.pixels, concurrent[i].face_id.pixels) << i;
  }
  EXPECT_EQ(concurrent[1].rgb.width, 90);
  EXPECT_EQ(concurrent[0].rgb.width, wall.view.camera.width);
}

TEST(ViewRenderer, RejectsBadOptions) {
  TexturedWall wall;
  ViewRenderOptions options;
  options.outdoor_exposure = 0.0f;
  EXPECT_THROW(ViewRenderer(wall.world.scene, *wall.world.caster, options), std::invalid_argument);
  options = {};
  options.read_noise = -1.0f;
  EXPECT_THROW(ViewRenderer(wall.world.scene, *wall.world.caster, options), std::invalid_argument);
  options = {};
  options.indoor_brightness = std::numeric_limits<float>::quiet_NaN();
  EXPECT_THROW(ViewRenderer(wall.world.scene, *wall.world.caster, options), std::invalid_argument);
  options = {};
  options.texture_samples = 0;
  EXPECT_THROW(ViewRenderer(wall.world.scene, *wall.world.caster, options), std::invalid_argument);
  options.texture_samples = 17;
  EXPECT_THROW(ViewRenderer(wall.world.scene, *wall.world.caster, options), std::invalid_argument);
}

// Mean and standard deviation of the images' luminance over every pixel.
std::pair<double, double> LuminanceStats(const render::Image<geom::Rgb8>& image) {
  double sum = 0.0, sum2 = 0.0;
  for (const geom::Rgb8& c : image.pixels) {
    const double l = Luminance(Rgb(Linear(c[0]), Linear(c[1]), Linear(c[2])));
    sum += l;
    sum2 += l * l;
  }
  const double n = static_cast<double>(image.pixels.size());
  return {sum / n, std::sqrt(std::max(0.0, sum2 / n - (sum / n) * (sum / n)))};
}

TEST(ViewRenderer, PixelsAverageTheTextureOverTheirFootprint) {
  // Bricks of 6 x 3 cm seen from 3 m at 40 px focal length: a pixel spans 7.5 cm of wall, so a
  // point sample is one brick or joint at random and the footprint's mean is nearly the same
  // everywhere.
  World world;
  SceneBuilder builder(&world.scene);
  Material brick;
  brick.name = "fine brick";
  brick.kind = MaterialKind::kBrick;
  brick.base = {0.15f, 0.08f, 0.05f};  // dark enough that the sunlit wall does not saturate
  brick.accent = {0.25f, 0.25f, 0.22f};
  brick.detail = {0.03f, 0.03f, 0.03f};
  brick.feature_size = 0.06f;
  brick.contrast = 0.5f;
  brick.noise = 0.3f;
  const int fine = builder.AddMaterial(brick);
  const int flat = builder.AddMaterial(Uniform(0.4f));
  builder.AddPolygon({{-4, 0, 0}, {-4, 0, 3}, {1, 0, 3}, {1, 0, 0}}, Vector3d::UnitX(), fine, 0);
  builder.AddPolygon({{9, 0, 0}, {9, 0, 3}, {14, 0, 3}, {14, 0, 0}}, Vector3d::UnitX(), flat, 0);
  world.Commit();
  auto render = [&](int samples, const Vector3d& x) {
    ViewRenderOptions options = Noiseless();
    options.texture_samples = samples;
    const ViewRenderer renderer(world.scene, *world.caster, options);
    return renderer.Render(View(40, 30, 40.0, geom::LookAt(Vector3d(x.x(), -3, 1.5), x)), 1).rgb;
  };
  const Vector3d bricks(-1.5, 0, 1.5), plain(11.5, 0, 1.5);
  const render::Image<geom::Rgb8> point = render(1, bricks), box = render(4, bricks);
  const render::Image<geom::Rgb8> converged = render(16, bricks);
  const auto [mean_point, std_point] = LuminanceStats(point);
  const auto [mean_box, std_box] = LuminanceStats(box);
  ASSERT_GT(std_point, 0.1 * mean_point);  // point samples do see bricks and joints
  EXPECT_LT(std_box, 0.5 * std_point) << "point " << std_point << ", box " << std_box;
  // Each box-filtered pixel is near the footprint's mean (16 x 16 samples); a point sample is not.
  auto mean_abs_diff = [&](const render::Image<geom::Rgb8>& image) {
    double sum = 0.0;
    for (size_t i = 0; i < image.pixels.size(); ++i) {
      for (int c = 0; c < 3; ++c) sum += std::abs(image.pixels[i][c] - converged.pixels[i][c]);
    }
    return sum / (3.0 * static_cast<double>(image.pixels.size()));
  };
  EXPECT_LT(mean_abs_diff(box), 3.0);
  EXPECT_GT(mean_abs_diff(point), 4.0 * mean_abs_diff(box));
  // A uniform wall is the same whatever the samples.
  const render::Image<geom::Rgb8> one = render(1, plain), three = render(3, plain);
  for (size_t i = 0; i < one.pixels.size(); ++i) ExpectRgbNear(three.pixels[i], one.pixels[i]);

  // With no footprint, the filtered albedo is the point's.
  ViewRenderer renderer(world.scene, *world.caster, Noiseless());
  for (int face : {0, 1}) {
    const Rgb sampled = renderer.Albedo(face, 0.3f, 0.2f);
    const Rgb filtered = renderer.FilteredAlbedo(face, 0.3f, 0.2f, Eigen::Vector2f::Zero(),
                                                 Eigen::Vector2f::Zero(), 3);
    EXPECT_LT((sampled - filtered).cwiseAbs().maxCoeff(), 1e-6f);
  }
}

}  // namespace
}  // namespace scanmerge::sim
