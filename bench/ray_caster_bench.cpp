// Ray caster throughput on a scene of about 1M triangles: primary camera rays of a 1152x768 image
// (the capture rigs' default resolution), random incoherent rays, the planner's 1000-ray bundles,
// the BVH build. Thread counts 1 and 0 (every hardware thread); times are wall-clock.
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <numbers>
#include <random>
#include <vector>

#include <benchmark/benchmark.h>
#include <Eigen/Geometry>

#include "geom/camera.h"
#include "geom/mesh.h"
#include "geom/rigid3.h"
#include "render/camera_rays.h"
#include "render/ray_caster.h"

namespace scanmerge::render {
namespace {

constexpr double kPi = std::numbers::pi;
constexpr int kWidth = 1152, kHeight = 768;

geom::Mesh UvSphere(int slices, int stacks, float radius, const Eigen::Vector3f& centre) {
  geom::Mesh mesh;
  mesh.vertices.push_back(centre + Eigen::Vector3f(0, 0, radius));
  for (int i = 1; i < stacks; ++i) {
    const double theta = kPi * i / stacks;
    for (int j = 0; j < slices; ++j) {
      const double phi = 2.0 * kPi * j / slices;
      const Eigen::Vector3d p(std::sin(theta) * std::cos(phi), std::sin(theta) * std::sin(phi),
                              std::cos(theta));
      mesh.vertices.push_back(centre + radius * p.cast<float>());
    }
  }
  mesh.vertices.push_back(centre - Eigen::Vector3f(0, 0, radius));
  const int south = static_cast<int>(mesh.vertices.size()) - 1;
  auto ring = [&](int i, int j) { return 1 + (i - 1) * slices + (j % slices); };
  for (int j = 0; j < slices; ++j) {
    mesh.triangles.emplace_back(0, ring(1, j), ring(1, j + 1));
    for (int i = 1; i + 1 < stacks; ++i) {
      mesh.triangles.emplace_back(ring(i, j), ring(i + 1, j), ring(i + 1, j + 1));
      mesh.triangles.emplace_back(ring(i, j), ring(i + 1, j + 1), ring(i, j + 1));
    }
    mesh.triangles.emplace_back(ring(stacks - 1, j), south, ring(stacks - 1, j + 1));
  }
  return mesh;
}

// 25 spheres of 39 600 faces on a 5 x 5 grid, 3 m apart, over a ground quad: 990 002 triangles.
std::vector<geom::Mesh> SphereField() {
  std::vector<geom::Mesh> meshes;
  geom::Mesh ground;
  ground.vertices = {{-60, -60, -1.5f}, {60, -60, -1.5f}, {60, 60, -1.5f}, {-60, 60, -1.5f}};
  ground.triangles = {{0, 1, 2}, {0, 2, 3}};
  meshes.push_back(ground);
  for (int i = -2; i <= 2; ++i) {
    for (int j = -2; j <= 2; ++j)
      meshes.push_back(UvSphere(200, 100, 1.2f, Eigen::Vector3f(3 * i, 3 * j, 0)));
  }
  return meshes;
}

const std::vector<geom::Mesh>& Scene() {
  static const std::vector<geom::Mesh> scene = SphereField();
  return scene;
}

const RayCaster& Caster(int threads) {
  static const RayCaster one(Scene(), RayCasterOptions{1});
  static const RayCaster all(Scene(), RayCasterOptions{0});
  return threads == 1 ? one : all;
}

// A 35 mm lens on a 36 x 24 mm sensor at 1152 x 768 (Table I, scaled), seeing the field obliquely
// from (0, -14, 9): every pixel sees a sphere or the ground.
geom::Camera Camera() { return geom::Camera::Pinhole(1, kWidth, kHeight, 1120, 1120, 576, 384); }

geom::Rigid3 CamFromWorld() {
  const Eigen::Vector3d eye(0, -14, 9);
  const Eigen::Vector3d forward = (Eigen::Vector3d::Zero() - eye).normalized();
  const Eigen::Vector3d right = forward.cross(Eigen::Vector3d::UnitZ()).normalized();
  const Eigen::Vector3d down = forward.cross(right);
  Eigen::Matrix3d cam_from_world;
  cam_from_world << right.transpose(), down.transpose(), forward.transpose();
  return geom::Rigid3(Eigen::Quaterniond(cam_from_world), -(cam_from_world * eye));
}

std::vector<Ray> RandomRays(size_t n) {
  std::mt19937 rng(1);
  std::uniform_real_distribution<float> xy(-7.0f, 7.0f), z(-1.4f, 2.0f);
  std::normal_distribution<float> gauss;
  std::vector<Ray> rays(n);
  for (Ray& ray : rays) {
    ray.origin = Eigen::Vector3f(xy(rng), xy(rng), z(rng));
    ray.direction = Eigen::Vector3f(gauss(rng), gauss(rng), gauss(rng)).normalized();
  }
  return rays;
}

void SetRayCounters(benchmark::State& state, double rays_per_iteration, const char* per_what) {
  state.SetItemsProcessed(static_cast<int64_t>(state.iterations() * rays_per_iteration));
  state.counters[per_what] =
      benchmark::Counter(static_cast<double>(state.iterations()), benchmark::Counter::kIsRate);
}

void BM_Build(benchmark::State& state) {
  const std::vector<geom::Mesh>& scene = Scene();
  for (auto _ : state) {
    RayCaster caster(scene);
    benchmark::DoNotOptimize(caster.NumTriangles());
  }
  state.counters["triangles"] = static_cast<double>(Caster(0).NumTriangles());
}

void BM_PrimaryRays(benchmark::State& state) {
  const RayCaster& caster = Caster(static_cast<int>(state.range(0)));
  const Image<Eigen::Vector3f> directions = CameraRayDirections(Camera());
  const geom::Rigid3 cam_from_world = CamFromWorld();
  int64_t hits = 0;
  for (auto _ : state) {
    const Image<Hit> image = CastCameraHits(caster, directions, cam_from_world);
    hits = std::count_if(image.pixels.begin(), image.pixels.end(),
                         [](const Hit& h) { return h.valid(); });
  }
  SetRayCounters(state, kWidth * kHeight, "images/s");
  state.counters["hit_share"] = static_cast<double>(hits) / (kWidth * kHeight);
}

void BM_CameraImages(benchmark::State& state) {
  const RayCaster& caster = Caster(static_cast<int>(state.range(0)));
  const Image<Eigen::Vector3f> directions = CameraRayDirections(Camera());
  const geom::Rigid3 cam_from_world = CamFromWorld();
  for (auto _ : state) benchmark::DoNotOptimize(CastCamera(caster, directions, cam_from_world));
  SetRayCounters(state, kWidth * kHeight, "images/s");
}

void BM_IncoherentIntersect(benchmark::State& state) {
  const RayCaster& caster = Caster(static_cast<int>(state.range(0)));
  const std::vector<Ray> rays = RandomRays(kWidth * kHeight);
  std::vector<Hit> hits(rays.size());
  for (auto _ : state) {
    caster.Intersect(rays, hits);
    benchmark::ClobberMemory();
  }
  SetRayCounters(state, static_cast<double>(rays.size()), "batches/s");
}

void BM_IncoherentOccluded(benchmark::State& state) {
  const RayCaster& caster = Caster(static_cast<int>(state.range(0)));
  const std::vector<Ray> rays = RandomRays(kWidth * kHeight);
  std::vector<uint8_t> occluded(rays.size());
  for (auto _ : state) {
    caster.Occluded(rays, occluded);
    benchmark::ClobberMemory();
  }
  SetRayCounters(state, static_cast<double>(rays.size()), "batches/s");
}

// The planner's query: 1000 requested (998 cast) rays from one station.
void BM_PlannerSphere1000(benchmark::State& state) {
  const RayCaster& caster = Caster(static_cast<int>(state.range(0)));
  const std::vector<Ray> stations = RandomRays(64);
  size_t k = 0, rays = 0;
  for (auto _ : state) {
    const SphereCast cast = CastSphere(caster, stations[k++ % stations.size()].origin, 1000);
    rays = cast.hits.size();
    benchmark::DoNotOptimize(cast.hits.data());
  }
  SetRayCounters(state, static_cast<double>(rays), "stations/s");
}

// The one-off cost of a distorted camera's directions (Newton undistortion per pixel).
void BM_DistortedDirections(benchmark::State& state) {
  geom::Camera camera;
  camera.model = geom::CameraModel::kOpenCV;
  camera.width = kWidth;
  camera.height = kHeight;
  camera.params = {1120, 1120, 576, 384, -0.1, 0.01, 0.001, -0.001};
  for (auto _ : state) benchmark::DoNotOptimize(CameraRayDirections(camera));
  SetRayCounters(state, kWidth * kHeight, "cameras/s");
}

BENCHMARK(BM_Build)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_PrimaryRays)->Arg(1)->Arg(0)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_CameraImages)->Arg(1)->Arg(0)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_IncoherentIntersect)->Arg(1)->Arg(0)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_IncoherentOccluded)->Arg(1)->Arg(0)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_PlannerSphere1000)->Arg(1)->Arg(0)->Unit(benchmark::kMicrosecond)->UseRealTime();
BENCHMARK(BM_DistortedDirections)->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace
}  // namespace scanmerge::render
