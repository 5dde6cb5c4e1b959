// Images/s and rays/s of the synthetic world's camera (by image width and texture samples per
// pixel axis), and the laser scanner's points/s, on the tiny temple.
#include <benchmark/benchmark.h>

#include "render/ray_caster.h"
#include "sim/laser_scanner.h"
#include "sim/rigs.h"
#include "sim/temple.h"
#include "sim/view_renderer.h"

namespace scanmerge::sim {
namespace {

struct Fixture {
  Fixture()
      : scene(GenerateTemple(LoadTempleRecipe(TempleRecipePath(SCANMERGE_ASSETS_DIR), "tiny"), 1)),
        caster(std::span<const geom::Mesh>(&scene.mesh, 1)),
        renderer(scene, caster) {}
  Scene scene;
  render::RayCaster caster;
  ViewRenderer renderer;  // default options
};

Fixture& World() {
  static Fixture fixture;
  return fixture;
}

void BM_RenderGroundView(benchmark::State& state) {
  Fixture& world = World();
  GroundStation station;
  station.floor_point =
      Eigen::Vector3d(world.scene.ground[0].outer.center().x(),
                      world.scene.ground[0].outer.center().y(), world.scene.ground[0].z);
  const int width = static_cast<int>(state.range(0)), height = width * 2 / 3;
  GroundRigOptions rig;
  const auto views = GroundStationViews(station, CameraFromLens(1, width, height, 35, 36), rig);
  ViewRenderOptions options;
  options.texture_samples = static_cast<int>(state.range(1));
  const ViewRenderer renderer(world.scene, world.caster, options);
  size_t i = 0;
  for (auto _ : state) {
    benchmark::DoNotOptimize(renderer.Render(views[i++ % views.size()], 1));
  }
  state.SetItemsProcessed(state.iterations());
  state.counters["rays/s"] = benchmark::Counter(
      static_cast<double>(state.iterations()) * width * height, benchmark::Counter::kIsRate);
}
BENCHMARK(BM_RenderGroundView)
    ->ArgsProduct({{576, 1152}, {1, 2, 3}})
    ->ArgNames({"width", "samples"})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();

void BM_LaserScan(benchmark::State& state) {
  Fixture& world = World();
  LaserScannerOptions options;
  options.angular_step_deg = 0.2;
  const Eigen::Vector3d centre(world.scene.ground[0].outer.center().x(),
                               world.scene.ground[0].outer.center().y(),
                               world.scene.ground[0].z + 1.5);
  size_t points = 0;
  for (auto _ : state) {
    points += SimulateScan(world.renderer, geom::Rigid3(Eigen::Quaterniond::Identity(), centre),
                           false, options, 1)
                  .size();
  }
  state.counters["points/s"] =
      benchmark::Counter(static_cast<double>(points), benchmark::Counter::kIsRate);
  state.counters["rays/s"] = benchmark::Counter(
      static_cast<double>(state.iterations()) * options.NumColumns() * options.NumRows(),
      benchmark::Counter::kIsRate);
}
BENCHMARK(BM_LaserScan)->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace
}  // namespace scanmerge::sim
