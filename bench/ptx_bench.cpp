// PTX read speed: a ~1M-cell file (two scans, 1000 x 500 cells each, ~10 % missing), written once
// in setup, then read through PtxReader. Reports MB/s of file text and points/s of kept points.
#include <benchmark/benchmark.h>
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <random>
#include <string>
#include <vector>

#include "geom/ptx.h"

namespace scanmerge::geom {
namespace {

// A scanner-like scan: ranges of a few metres to tens of metres on a spherical grid.
Scan MakeScan(uint32_t cols, uint32_t rows, bool colour, uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> unit(0.0f, 1.0f);
  Scan scan;
  scan.grid_cols = cols;
  scan.grid_rows = rows;
  for (uint32_t col = 0; col < cols; ++col) {
    const float azimuth = 6.2831853f * col / cols;
    for (uint32_t row = 0; row < rows; ++row) {
      if (unit(rng) < 0.1f) continue;
      const float elevation = -0.96f + 2.53f * row / rows;
      const float range = 2.0f + 40.0f * unit(rng);
      scan.points.xyz.emplace_back(range * std::cos(elevation) * std::cos(azimuth),
                                   range * std::cos(elevation) * std::sin(azimuth),
                                   range * std::sin(elevation));
      scan.points.intensity.push_back(unit(rng));
      if (colour) {
        scan.points.rgb.push_back({static_cast<uint8_t>(rng()), static_cast<uint8_t>(rng()),
                                   static_cast<uint8_t>(rng())});
      }
      scan.grid_index.push_back(row * cols + col);
    }
  }
  scan.world_from_scan =
      Rigid3(Eigen::Quaterniond(Eigen::AngleAxisd(0.3, Eigen::Vector3d::UnitZ())),
             Eigen::Vector3d(558312.218127, 5240857.469093, 76.298415));
  return scan;
}

// The two input files (xyzi and xyzirgb), written on first use and removed at exit.
class BenchFiles {
 public:
  ~BenchFiles() {
    for (const std::string& path : paths_) {
      if (!path.empty()) std::filesystem::remove(path);
    }
  }
  const std::string& Get(bool colour) {
    std::string& path = paths_[colour ? 1 : 0];
    if (path.empty()) {
      path = (std::filesystem::temp_directory_path() /
              ("scanmerge_bench_" + std::to_string(::getpid()) + (colour ? "_rgb.ptx" : ".ptx")))
                 .string();
      WritePtx(path, {MakeScan(1000, 500, colour, 1), MakeScan(1000, 500, colour, 2)});
    }
    return path;
  }

 private:
  std::string paths_[2];
};

BenchFiles& Files() {
  static BenchFiles files;
  return files;
}

void BM_PtxRead(benchmark::State& state) {
  const std::string& path = Files().Get(state.range(0) != 0);
  const auto bytes = static_cast<int64_t>(std::filesystem::file_size(path));
  int64_t points = 0;
  for (auto _ : state) {
    PtxReader reader(path);
    Scan scan;
    while (reader.Next(&scan)) {
      points += static_cast<int64_t>(scan.size());
      benchmark::DoNotOptimize(scan.points.xyz.data());
    }
  }
  state.SetBytesProcessed(bytes * state.iterations());
  state.counters["points/s"] =
      benchmark::Counter(static_cast<double>(points), benchmark::Counter::kIsRate);
  state.counters["file_MB"] = static_cast<double>(bytes) / 1e6;
}
BENCHMARK(BM_PtxRead)->Arg(0)->Arg(1)->ArgName("rgb")->Unit(benchmark::kMillisecond);

void BM_PtxWrite(benchmark::State& state) {
  const std::vector<Scan> scans = {MakeScan(1000, 500, false, 1), MakeScan(1000, 500, false, 2)};
  const std::string path = (std::filesystem::temp_directory_path() /
                            ("scanmerge_bench_write_" + std::to_string(::getpid()) + ".ptx"))
                               .string();
  for (auto _ : state) WritePtx(path, scans);
  state.SetBytesProcessed(static_cast<int64_t>(std::filesystem::file_size(path)) *
                          state.iterations());
  std::filesystem::remove(path);
}
BENCHMARK(BM_PtxWrite)->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace scanmerge::geom
