// PLY speed on the common scan layout: binary little endian, x y z float + red green blue uchar (15
// bytes a point). The read figures are bytes of file a second; the target is at least 300 MB/s.
#include <unistd.h>

#include <filesystem>
#include <random>
#include <string>

#include <benchmark/benchmark.h>

#include "geom/ply.h"

namespace scanmerge::geom {
namespace {

constexpr size_t kNumPoints = 4'000'000;

PointCloud MakeCloud() {
  std::mt19937 rng(1);
  std::uniform_real_distribution<float> coord(-50, 50);
  PointCloud cloud;
  cloud.Reserve(kNumPoints, true, false, false);
  for (size_t i = 0; i < kNumPoints; ++i) {
    cloud.xyz.emplace_back(coord(rng), coord(rng), coord(rng));
    cloud.rgb.push_back(
        {static_cast<uint8_t>(i), static_cast<uint8_t>(i >> 8), static_cast<uint8_t>(i >> 16)});
  }
  return cloud;
}

// One cloud and one file for all benchmarks, removed at exit.
struct Fixture {
  Fixture()
      : folder(std::filesystem::temp_directory_path() /
               ("scanmerge_ply_bench_" + std::to_string(::getpid()))),
        path((folder / "cloud.ply").string()),
        cloud(MakeCloud()) {
    std::filesystem::create_directories(folder);
    WritePly(path, cloud);
    file_size = std::filesystem::file_size(path);
  }
  ~Fixture() {
    std::error_code ec;
    std::filesystem::remove_all(folder, ec);
  }
  std::filesystem::path folder;
  std::string path;
  PointCloud cloud;
  uint64_t file_size = 0;
};

Fixture& GetFixture() {
  static Fixture fixture;
  return fixture;
}

void BM_ReadPlyPoints(benchmark::State& state) {
  const Fixture& fixture = GetFixture();
  for (auto _ : state) {
    PointCloud cloud = ReadPlyPoints(fixture.path);
    benchmark::DoNotOptimize(cloud.xyz.data());
    if (cloud.size() != kNumPoints) state.SkipWithError("wrong point count");
  }
  state.SetBytesProcessed(static_cast<int64_t>(state.iterations() * fixture.file_size));
  state.counters["points/s"] = benchmark::Counter(
      static_cast<double>(state.iterations() * kNumPoints), benchmark::Counter::kIsRate);
}
BENCHMARK(BM_ReadPlyPoints)->Unit(benchmark::kMillisecond)->UseRealTime();

// Chunks of state.range(0) points into one reused PointCloud.
void BM_PlyVertexStream(benchmark::State& state) {
  const Fixture& fixture = GetFixture();
  const size_t chunk_size = static_cast<size_t>(state.range(0));
  PointCloud chunk;
  for (auto _ : state) {
    PlyVertexStream stream(fixture.path);
    size_t total = 0;
    while (const size_t n = stream.Next(chunk_size, &chunk)) {
      benchmark::DoNotOptimize(chunk.xyz.data());
      total += n;
    }
    if (total != kNumPoints) state.SkipWithError("wrong point count");
  }
  state.SetBytesProcessed(static_cast<int64_t>(state.iterations() * fixture.file_size));
}
BENCHMARK(BM_PlyVertexStream)
    ->Arg(1 << 16)
    ->Arg(1 << 20)
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();

// Includes the fsync and rename of AtomicFile.
void BM_WritePly(benchmark::State& state) {
  const Fixture& fixture = GetFixture();
  const std::string out = (fixture.folder / "written.ply").string();
  PlyWriteOptions options;
  options.format = static_cast<PlyFormat>(state.range(0));
  uint64_t bytes = 0;
  for (auto _ : state) {
    WritePly(out, fixture.cloud, {}, options);
    bytes += std::filesystem::file_size(out);
  }
  state.SetBytesProcessed(static_cast<int64_t>(bytes));
  state.SetLabel(options.format == PlyFormat::kAscii ? "ascii" : "binary_little_endian");
}
BENCHMARK(BM_WritePly)
    ->Arg(static_cast<int>(PlyFormat::kBinaryLittleEndian))
    ->Arg(static_cast<int>(PlyFormat::kAscii))
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();

}  // namespace
}  // namespace scanmerge::geom
