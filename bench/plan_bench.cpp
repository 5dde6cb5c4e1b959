// The scan planner on a mesh of about 1M faces (a bumpy 100 x 100 m terrain with walls): the
// planner's rays (CastStationRays, BVH build included; and its Embree stream alone) against a
// plain rtcIntersect1 loop over the same rays on the same mesh, and the whole plan (rays, Eq. aim
// over every facet, Algorithm 1) for 200 stations. Target: the whole plan under 2 s on 2 cores.
#include <cmath>
#include <cstdint>
#include <span>
#include <vector>

#include <benchmark/benchmark.h>
#include <embree3/rtcore.h>

#include "geom/mesh.h"
#include "pipeline/plan_stage.h"
#include "render/camera_rays.h"
#include "render/ray_caster.h"

namespace scanmerge::pipeline {
namespace {

// (n - 1)^2 * 2 terrain triangles plus 16 walls of 2 triangles: n = 709 gives 1 002 560 faces.
const geom::Mesh& Terrain() {
  static const geom::Mesh mesh = [] {
    const int n = 709;
    const float size = 100.0f;
    geom::Mesh m;
    m.vertices.reserve(size_t(n) * n);
    for (int j = 0; j < n; ++j) {
      for (int i = 0; i < n; ++i) {
        const float x = size * i / (n - 1) - size / 2, y = size * j / (n - 1) - size / 2;
        m.vertices.emplace_back(x, y, 0.3f * std::sin(0.7f * x) * std::cos(0.5f * y));
      }
    }
    for (int j = 0; j + 1 < n; ++j) {
      for (int i = 0; i + 1 < n; ++i) {
        const int a = j * n + i;
        m.triangles.emplace_back(a, a + 1, a + n + 1);
        m.triangles.emplace_back(a, a + n + 1, a + n);
      }
    }
    for (int w = 0; w < 16; ++w) {
      const float x = -40.0f + 5.0f * w;
      const int base = int(m.vertices.size());
      m.vertices.insert(m.vertices.end(), {{x, -10, 0}, {x, 10, 0}, {x, 10, 6.0f}, {x, -10, 6.0f}});
      m.triangles.emplace_back(base, base + 1, base + 2);
      m.triangles.emplace_back(base, base + 2, base + 3);
    }
    return m;
  }();
  return mesh;
}

// 200 stations on a 20 x 10 grid, 1.5 m above the ground.
std::vector<PotentialStation> Stations() {
  std::vector<PotentialStation> stations(200);
  for (int k = 0; k < 200; ++k) {
    stations[k].position = Eigen::Vector3d(-45.0 + 4.7 * (k % 20), -45.0 + 9.5 * (k / 20), 1.8);
  }
  return stations;
}

void BM_PlannerRays(benchmark::State& state) {
  const geom::Mesh& mesh = Terrain();
  std::vector<PotentialStation> stations = Stations();
  PlanStageOptions options;
  options.threads = int(state.range(0));
  const size_t rays = stations.size() * render::DesernoSphereDirections(options.rays).size();
  for (auto _ : state) {
    CastStationRays(mesh, options, stations);  // the BVH build included, as a plan does
    benchmark::DoNotOptimize(stations[0].facets.data());
  }
  state.SetItemsProcessed(int64_t(state.iterations() * rays));
  state.counters["faces"] = double(mesh.NumFaces());
}
BENCHMARK(BM_PlannerRays)->Arg(1)->Arg(0)->Unit(benchmark::kMillisecond)->UseRealTime();

// The planner's stream alone (the BVH built outside the timing), as CastStationRays casts it.
void BM_PlannerStream(benchmark::State& state) {
  const geom::Mesh& mesh = Terrain();
  render::RayCasterOptions options;
  options.threads = int(state.range(0));
  const render::RayCaster caster(std::span<const geom::Mesh>(&mesh, 1), options);
  const std::vector<PotentialStation> stations = Stations();
  const std::vector<Eigen::Vector3f> directions = render::DesernoSphereDirections(1000);
  const size_t n = directions.size(), rays = stations.size() * n;
  std::vector<int32_t> facet(rays);
  for (auto _ : state) {
    caster.IntersectStream(
        rays,
        [&](size_t first, std::span<render::Ray> block) {
          for (size_t k = 0; k < block.size(); ++k) {
            block[k].origin = stations[(first + k) / n].position.cast<float>();
            block[k].direction = directions[(first + k) % n];
          }
        },
        [&](size_t first, std::span<const render::Ray>, std::span<const render::Hit> hits) {
          for (size_t k = 0; k < hits.size(); ++k) facet[first + k] = int32_t(hits[k].prim_id);
        },
        render::RayCoherence::kCoherent);
    benchmark::DoNotOptimize(facet.data());
  }
  state.SetItemsProcessed(int64_t(state.iterations() * rays));
}
BENCHMARK(BM_PlannerStream)->Arg(1)->Arg(0)->Unit(benchmark::kMillisecond)->UseRealTime();

// The same rays, one rtcIntersect1 each on one thread, the BVH built outside the timing.
void BM_PlainIntersect1(benchmark::State& state) {
  const geom::Mesh& mesh = Terrain();
  RTCDevice device = rtcNewDevice(nullptr);
  RTCScene scene = rtcNewScene(device);
  RTCGeometry geometry = rtcNewGeometry(device, RTC_GEOMETRY_TYPE_TRIANGLE);
  auto* vertices = static_cast<float*>(rtcSetNewGeometryBuffer(geometry, RTC_BUFFER_TYPE_VERTEX, 0,
                                                               RTC_FORMAT_FLOAT3, 3 * sizeof(float),
                                                               mesh.NumVertices()));
  for (size_t v = 0; v < mesh.NumVertices(); ++v) {
    for (int c = 0; c < 3; ++c) vertices[3 * v + c] = mesh.vertices[v][c];
  }
  auto* indices = static_cast<uint32_t*>(rtcSetNewGeometryBuffer(
      geometry, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3, 3 * sizeof(uint32_t), mesh.NumFaces()));
  for (size_t f = 0; f < mesh.NumFaces(); ++f) {
    for (int c = 0; c < 3; ++c) indices[3 * f + c] = uint32_t(mesh.triangles[f][c]);
  }
  rtcCommitGeometry(geometry);
  rtcAttachGeometry(scene, geometry);
  rtcReleaseGeometry(geometry);
  rtcCommitScene(scene);

  const std::vector<PotentialStation> stations = Stations();
  const std::vector<Eigen::Vector3f> directions = render::DesernoSphereDirections(1000);
  int64_t hits = 0;
  for (auto _ : state) {
    RTCIntersectContext context;
    rtcInitIntersectContext(&context);
    for (const PotentialStation& s : stations) {
      for (const Eigen::Vector3f& d : directions) {
        RTCRayHit rayhit;
        rayhit.ray.org_x = float(s.position.x());
        rayhit.ray.org_y = float(s.position.y());
        rayhit.ray.org_z = float(s.position.z());
        rayhit.ray.dir_x = d.x();
        rayhit.ray.dir_y = d.y();
        rayhit.ray.dir_z = d.z();
        rayhit.ray.tnear = 0.0f;
        rayhit.ray.tfar = INFINITY;
        rayhit.ray.mask = 0xFFFFFFFFu;  // Debian's Embree has ray masks on
        rayhit.ray.flags = 0;
        rayhit.ray.time = 0.0f;
        rayhit.hit.geomID = RTC_INVALID_GEOMETRY_ID;
        rtcIntersect1(scene, &context, &rayhit);
        hits += rayhit.hit.geomID != RTC_INVALID_GEOMETRY_ID;
      }
    }
  }
  benchmark::DoNotOptimize(hits);
  state.SetItemsProcessed(int64_t(state.iterations() * stations.size() * directions.size()));
  rtcReleaseScene(scene);
  rtcReleaseDevice(device);
}
BENCHMARK(BM_PlainIntersect1)->Unit(benchmark::kMillisecond)->UseRealTime();

// The whole plan of 200 stations: rays, a_m of every facet, the greedy selection.
void BM_WholePlan200(benchmark::State& state) {
  const geom::Mesh& mesh = Terrain();
  PlanStageOptions options;
  options.threads = int(state.range(0));
  size_t selected = 0;
  for (auto _ : state) {
    std::vector<PotentialStation> stations = Stations();
    selected = PlanStations(mesh, options, stations).steps.size();
  }
  state.counters["selected"] = double(selected);
  state.counters["faces"] = double(mesh.NumFaces());
}
BENCHMARK(BM_WholePlan200)->Arg(0)->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace
}  // namespace scanmerge::pipeline
