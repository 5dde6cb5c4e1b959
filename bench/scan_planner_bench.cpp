// The scan-station planner (Sec. III-B) at the paper's scale and beyond: 200 potential locations of
// 1000 rays each over a mesh of 200k facets. Facet sets are synthetic (each station sees a window
// of the facets along a walk, as rays from neighbouring stations do, so neighbours overlap); Eq.
// aim's a_m is timed on a 200k-facet grid mesh with facets 5 cm apart and r_f = 0.1 m.
#include <algorithm>
#include <cstdint>
#include <random>
#include <vector>

#include <benchmark/benchmark.h>

#include "geom/mesh.h"
#include "optimize/scan_planner.h"

namespace scanmerge::optimize {
namespace {

constexpr int kNumLocations = 200;
constexpr int kRaysPerLocation = 1000;
constexpr int kNumFacets = 200'000;

struct Input {
  std::vector<std::vector<int32_t>> facet_sets;
  std::vector<double> facet_values;
  std::vector<Eigen::Vector3d> positions;
  int64_t hits = 0;
};

const Input& GetInput() {
  static const Input input = [] {
    Input in;
    std::mt19937 rng(1);
    std::normal_distribution<double> offset(0.0, 3000.0);
    std::uniform_real_distribution<double> value(0.001, 0.05);
    for (int i = 0; i < kNumLocations; ++i) {
      // Stations walk along the facet order; each ray hits a facet near the station's own.
      const int centre = i * (kNumFacets / kNumLocations);
      std::vector<int32_t> set;
      for (int r = 0; r < kRaysPerLocation; ++r) {
        const int f = centre + static_cast<int>(offset(rng));
        set.push_back(((f % kNumFacets) + kNumFacets) % kNumFacets);
      }
      std::sort(set.begin(), set.end());
      set.erase(std::unique(set.begin(), set.end()), set.end());
      in.hits += static_cast<int64_t>(set.size());
      in.facet_sets.push_back(std::move(set));
      in.positions.emplace_back(0.1 * centre / 1000.0, 0.0, 0.0);
    }
    in.facet_values.resize(kNumFacets);
    for (double& v : in.facet_values) v = value(rng);
    return in;
  }();
  return input;
}

// A grid of (n x n) quads, two triangles each, 5 cm apart.
geom::Mesh GridMesh(int n) {
  geom::Mesh mesh;
  for (int y = 0; y <= n; ++y) {
    for (int x = 0; x <= n; ++x) mesh.vertices.emplace_back(0.05f * x, 0.05f * y, 0.0f);
  }
  const auto v = [n](int x, int y) { return y * (n + 1) + x; };
  for (int y = 0; y < n; ++y) {
    for (int x = 0; x < n; ++x) {
      mesh.triangles.emplace_back(v(x, y), v(x + 1, y), v(x + 1, y + 1));
      mesh.triangles.emplace_back(v(x, y), v(x + 1, y + 1), v(x, y + 1));
    }
  }
  return mesh;
}

// Arguments: the grid's quads a side (317: 200 978 facets, 707: 999 698) and threads (0: every
// hardware thread).
void BM_FacetSupportAreas(benchmark::State& state) {
  const geom::Mesh mesh = GridMesh(static_cast<int>(state.range(0)));
  const int threads = static_cast<int>(state.range(1));
  for (auto _ : state) benchmark::DoNotOptimize(FacetSupportAreas(mesh, 0.1, threads));
  state.counters["facets"] = static_cast<double>(mesh.NumFaces());
}

void BM_Plan(benchmark::State& state) {
  const Input& in = GetInput();
  ScanPlannerOptions options;
  options.coverage_threshold = static_cast<double>(state.range(0)) / 16.0;
  size_t selected = 0;
  for (auto _ : state) {
    const ScanPlan plan = PlanScanLocations(in.facet_sets, in.facet_values, options);
    selected = plan.steps.size();
    benchmark::DoNotOptimize(plan.steps.data());
  }
  state.counters["t_c"] = options.coverage_threshold;
  state.counters["selected"] = static_cast<double>(selected);
  state.counters["hits"] = static_cast<double>(in.hits);
}

void BM_CoverageCurve(benchmark::State& state) {
  const Input& in = GetInput();
  for (auto _ : state) benchmark::DoNotOptimize(CoverageCurve(in.facet_sets, in.facet_values));
  const std::vector<CoverageCurvePoint> curve = CoverageCurve(in.facet_sets, in.facet_values);
  for (const CoverageCurvePoint& p : curve) {
    state.counters["n@" + std::to_string(p.coverage_threshold).substr(0, 6)] = p.num_scans;
  }
}

void BM_MaxCoverage(benchmark::State& state) {
  const Input& in = GetInput();
  for (auto _ : state) {
    benchmark::DoNotOptimize(
        MaxCoverageSelection(in.facet_sets, in.facet_values, static_cast<int>(state.range(0))));
  }
}

void BM_Uniform(benchmark::State& state) {
  const Input& in = GetInput();
  for (auto _ : state) {
    benchmark::DoNotOptimize(UniformSelection(in.positions, static_cast<int>(state.range(0))));
  }
}

BENCHMARK(BM_FacetSupportAreas)
    ->Args({317, 1})
    ->Args({317, 0})
    ->Args({707, 0})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();
BENCHMARK(BM_Plan)->Arg(2)->Arg(16)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_CoverageCurve)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_MaxCoverage)->Arg(25)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_Uniform)->Arg(25)->Unit(benchmark::kMicrosecond)->UseRealTime();

}  // namespace
}  // namespace scanmerge::optimize
