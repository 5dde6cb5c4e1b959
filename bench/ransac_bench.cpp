// RANSAC + Umeyama similarity (the coarse registration of Sec. III-C) on 1000 and 10000
// correspondences with 70 % outliers: the paper's 100 samples, and 1000 for the higher confidence a
// caller may ask for. The time is dominated by scoring every pair against every sample.
#include <cstdint>
#include <random>
#include <vector>

#include <benchmark/benchmark.h>
#include <Eigen/Geometry>

#include "optimize/ransac.h"
#include "optimize/umeyama.h"

namespace scanmerge::optimize {
namespace {

struct Correspondences {
  std::vector<Eigen::Vector3d> source;
  std::vector<Eigen::Vector3d> target;
};

// Inliers: a known similarity plus 1 cm noise; outliers: random points over the same 40 m extent.
Correspondences Make(int count) {
  std::mt19937 rng(1);
  std::uniform_real_distribution<double> coord(-20.0, 20.0);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  std::normal_distribution<double> noise(0.0, 0.01);
  const geom::Sim3 truth(1.3, Eigen::Quaterniond(Eigen::AngleAxisd(0.5, Eigen::Vector3d::UnitZ())),
                         Eigen::Vector3d(100, -50, 3));
  Correspondences c;
  for (int i = 0; i < count; ++i) {
    const Eigen::Vector3d x(coord(rng), coord(rng), coord(rng));
    c.source.push_back(x);
    if (unit(rng) < 0.7) {
      c.target.push_back(truth * Eigen::Vector3d(coord(rng), coord(rng), coord(rng)));
    } else {
      c.target.push_back(truth * x + Eigen::Vector3d(noise(rng), noise(rng), noise(rng)));
    }
  }
  return c;
}

void BM_Ransac(benchmark::State& state) {
  const Correspondences c = Make(static_cast<int>(state.range(0)));
  Sim3RansacOptions options;
  options.num_samples = static_cast<int>(state.range(1));
  int inliers = 0;
  for (auto _ : state) {
    const Sim3RansacResult result = EstimateSim3Ransac(c.source, c.target, options);
    inliers = result.num_inliers;
    benchmark::DoNotOptimize(result.sim3);
  }
  state.counters["inliers"] = inliers;
  state.counters["pair_tests/s"] =
      benchmark::Counter(static_cast<double>(state.iterations()) * state.range(0) * state.range(1),
                         benchmark::Counter::kIsRate);
}

void BM_Umeyama(benchmark::State& state) {
  const Correspondences c = Make(static_cast<int>(state.range(0)));
  for (auto _ : state) benchmark::DoNotOptimize(EstimateSim3(c.source, c.target));
}

BENCHMARK(BM_Ransac)
    ->Args({1000, 100})
    ->Args({10000, 100})
    ->Args({1000, 1000})
    ->Args({10000, 1000})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();
BENCHMARK(BM_Umeyama)->Arg(3)->Arg(1000)->Arg(10000)->Unit(benchmark::kMicrosecond)->UseRealTime();

}  // namespace
}  // namespace scanmerge::optimize
