// Cross-domain matching and coarse registration (Sec. III-B, III-C): SIFT on one image the size of
// a cube face of the tiny world (384 x 384) and of a captured ground image (576 x 384), matching
// and verifying one pair, RegisterScan on a realistic set of correspondences (1000, 70 %
// outliers), and, when SCANMERGE_BENCH_WORKSPACE names a workspace with synth/ output, the whole
// match stage per scan on a copy of it (seconds per scan are its time / scans).
#include <cstdlib>
#include <filesystem>
#include <random>
#include <string>

#include <benchmark/benchmark.h>

#include "pipeline/feature_matching.h"
#include "pipeline/match_stage.h"
#include "pipeline/register_stage.h"
#include "pipeline/scan_set.h"

namespace scanmerge::pipeline {
namespace {

namespace fs = std::filesystem;

render::Image<geom::Rgb8> Texture(int width, int height, uint64_t seed) {
  std::mt19937_64 rng(seed);
  render::Image<geom::Rgb8> image(width, height, {128, 128, 128});
  for (int k = 0; k < width * height / 150; ++k) {
    const int size = 4 + static_cast<int>(rng() % 24);
    const int x0 = static_cast<int>(rng() % static_cast<uint64_t>(width));
    const int y0 = static_cast<int>(rng() % static_cast<uint64_t>(height));
    const geom::Rgb8 c = {static_cast<uint8_t>(rng()), static_cast<uint8_t>(rng()),
                          static_cast<uint8_t>(rng())};
    for (int y = y0; y < std::min(height, y0 + size); ++y) {
      for (int x = x0; x < std::min(width, x0 + size); ++x) image(x, y) = c;
    }
  }
  return image;
}

void BM_Sift(benchmark::State& state) {
  const render::Image<geom::Rgb8> image =
      Texture(static_cast<int>(state.range(0)), static_cast<int>(state.range(1)), 1);
  size_t keypoints = 0;
  for (auto _ : state) {
    const FeatureSet f = DetectSift(image, SiftOptions());
    keypoints = f.size();
    benchmark::DoNotOptimize(f.xy.data());
  }
  state.counters["keypoints"] = static_cast<double>(keypoints);
}
BENCHMARK(BM_Sift)->Args({384, 384})->Args({576, 384})->Unit(benchmark::kMillisecond);

// One pair: the same texture shifted, so that most matches verify.
void BM_MatchAndVerify(benchmark::State& state) {
  const render::Image<geom::Rgb8> a = Texture(576, 384, 2);
  render::Image<geom::Rgb8> b(576, 384, {128, 128, 128});
  for (int y = 0; y < 384; ++y) {
    for (int x = 20; x < 576; ++x) b(x, y) = a(x - 20, y);
  }
  const FeatureSet fa = DetectSift(a, SiftOptions());
  const FeatureSet fb = DetectSift(b, SiftOptions());
  MatchSummary summary;
  for (auto _ : state) {
    benchmark::DoNotOptimize(MatchAndVerify(fa, fb, MatchOptions(), &summary));
  }
  state.counters["keypoints"] = static_cast<double>(fa.size());
  state.counters["raw"] = summary.raw;
  state.counters["verified"] = summary.verified;
}
BENCHMARK(BM_MatchAndVerify)->Unit(benchmark::kMillisecond);

void BM_RegisterScan(benchmark::State& state) {
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> site(-15.0, 15.0);
  std::normal_distribution<double> noise(0.0, 0.02);
  const geom::Sim3 truth(0.98, Eigen::Quaterniond(Eigen::AngleAxisd(0.4, Eigen::Vector3d::UnitZ())),
                         Eigen::Vector3d(3, -2, 1));
  ScanMatches matches;
  matches.scan = "bench";
  for (int64_t i = 0; i < state.range(0); ++i) {
    Correspondence c;
    c.laser_index = i;
    c.point_in_scan = {site(rng), site(rng), 0.3 * site(rng)};
    c.point_in_sfm = i % 10 < 3
                         ? Eigen::Vector3d(truth * c.point_in_scan +
                                           Eigen::Vector3d(noise(rng), noise(rng), noise(rng)))
                         : Eigen::Vector3d(site(rng), site(rng), site(rng));
    c.source = SfmPointSource::kMesh;
    matches.correspondences.push_back(c);
  }
  const RegisterStageOptions options;
  size_t inliers = 0;
  for (auto _ : state) {
    const CoarseRegistration c = RegisterScan(matches, options);
    inliers = c.inliers_ground.size();
  }
  state.counters["inliers"] = static_cast<double>(inliers);
}
BENCHMARK(BM_RegisterScan)->Arg(1000)->Arg(10000)->Unit(benchmark::kMillisecond);

void BM_MatchStage(benchmark::State& state) {
  const char* source = std::getenv("SCANMERGE_BENCH_WORKSPACE");
  if (source == nullptr) {
    state.SkipWithError("set SCANMERGE_BENCH_WORKSPACE to a workspace with synth/ output");
    return;
  }
  const fs::path copy = fs::temp_directory_path() / "scanmerge_match_bench";
  fs::remove_all(copy);
  fs::copy(source, copy, fs::copy_options::recursive);
  fs::remove_all(copy / "matches");
  const size_t scans = ListScans(Workspace(copy)).size();
  MatchStageOptions options;
  options.figures_per_scan = 0;
  for (auto _ : state) {
    benchmark::DoNotOptimize(RunMatchStage(Workspace(copy), options, true));
  }
  state.counters["scans"] = static_cast<double>(scans);
  fs::remove_all(copy);
}
BENCHMARK(BM_MatchStage)->Iterations(1)->Unit(benchmark::kSecond);

}  // namespace
}  // namespace scanmerge::pipeline
