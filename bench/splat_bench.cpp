// Splatter throughput on the cube map of issue 5: points on a sphere of radius 10 m around the scan
// origin, in scan order, into six 3840 x 3840 faces. Two orders: rings of elevation, each swept in
// azimuth, at near uniform density; and columns, as a terrestrial scanner sweeps (the mirror turns
// in elevation, the head steps in azimuth), at equal angle steps, so ever denser towards the poles.
//   BM_CpuSplat20M/threads/order   Mpts/s (items_per_second) of a whole frame: Begin, Add, Finish;
//                                  order 0 rings, 1 columns
//   BM_FirstFrame20M         one frame into freshly allocated images
//   BM_GlSplat20M/ctx    the same frame through the GL splatter, OSMesa (0) or EGL (1); the label
//                        names the renderer (llvmpipe here: GL on the CPU)
//   BM_NaiveZBuffer20M       the same points through SplatProjection::Project into a plain 64-bit
//                            z-buffer, one thread: the baseline the splatter is measured against
//   BM_FullCube40M           6 faces with RGB, depth, index and hole filling, seconds per cube
//   BM_Stream100M            100M points made and added in chunks of 4M, never held at once
// The image buffers are allocated once per process and reused, as a pipeline reuses them across
// scans: first touching a gigabyte of fresh memory costs more than a frame on a virtual machine
// (BM_FirstFrame20M measures that case). Every benchmark reports the process's peak RSS; run one at
// a time (--benchmark_filter) for a peak that belongs to it alone, and process_cpu_ms, the user and
// system time of all its threads per iteration: on a shared machine the wall time says how long a
// frame took, that how much work it was.
#include <sys/resource.h>

#include <algorithm>
#include <bit>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <limits>
#include <memory>
#include <numbers>
#include <stdexcept>
#include <utility>
#include <vector>

#include <benchmark/benchmark.h>
#include <Eigen/Core>

#include "render/cpu_splatter.h"
#include "render/cube_map.h"
#include "render/gl_splatter.h"
#include "render/hole_fill.h"
#include "render/splat.h"

namespace scanmerge::render {
namespace {

constexpr int kFaceSize = 3840;
constexpr double kRadius = 10.0;

double PeakRssMegabytes() {
  rusage usage{};
  getrusage(RUSAGE_SELF, &usage);
  return usage.ru_maxrss / 1024.0;
}

// User and system time of the whole process, all threads: on a machine shared with other work the
// wall time says how long a frame took, this how much work it was.
double ProcessCpuSeconds() {
  rusage usage{};
  getrusage(RUSAGE_SELF, &usage);
  return usage.ru_utime.tv_sec + usage.ru_stime.tv_sec +
         1e-6 * (usage.ru_utime.tv_usec + usage.ru_stime.tv_usec);
}

// Calls emit(point, colour) for about n points in scan order: ring r of the rings at elevation
// -pi/2 + pi (r + 1/2) / rings has points in proportion to its circumference, so that the density
// is near uniform.
template <typename Emit>
void SweepSphere(int64_t n, const Emit& emit) {
  const int rings = static_cast<int>(std::lround(std::sqrt(std::numbers::pi * n / 4.0)));
  const double step = std::sqrt(4.0 * std::numbers::pi / n);
  for (int r = 0; r < rings; ++r) {
    const double elevation = -0.5 * std::numbers::pi + std::numbers::pi * (r + 0.5) / rings;
    const int count = std::max(
        1, static_cast<int>(std::lround(2.0 * std::numbers::pi * std::cos(elevation) / step)));
    const double horizontal = kRadius * std::cos(elevation), z = kRadius * std::sin(elevation);
    const double c = std::cos(2.0 * std::numbers::pi / count);
    const double s = std::sin(2.0 * std::numbers::pi / count);
    double ca = 1.0, sa = 0.0;  // azimuth by rotation: sincos per point would dominate
    for (int j = 0; j < count; ++j) {
      emit(Eigen::Vector3f(static_cast<float>(horizontal * ca), static_cast<float>(horizontal * sa),
                           static_cast<float>(z)),
           geom::Rgb8{static_cast<uint8_t>(r), static_cast<uint8_t>(j),
                      static_cast<uint8_t>(r ^ j)});
      const double next = ca * c - sa * s;
      sa = sa * c + ca * s;
      ca = next;
    }
  }
}

// Calls emit(point, colour) for about n points in columns: column c at azimuth 2 pi c / columns,
// its points from the nadir up to the zenith in steps of the same angle.
template <typename Emit>
void SweepColumns(int64_t n, const Emit& emit) {
  const double step = std::numbers::pi * std::sqrt(2.0 / n);
  const int columns = static_cast<int>(std::lround(2.0 * std::numbers::pi / step));
  const int rows = static_cast<int>(std::lround(std::numbers::pi / step));
  std::vector<double> horizontal(rows), z(rows);
  for (int r = 0; r < rows; ++r) {
    const double elevation = -0.5 * std::numbers::pi + std::numbers::pi * (r + 0.5) / rows;
    horizontal[r] = kRadius * std::cos(elevation);
    z[r] = kRadius * std::sin(elevation);
  }
  for (int c = 0; c < columns; ++c) {
    const double azimuth = 2.0 * std::numbers::pi * c / columns;
    const double ca = std::cos(azimuth), sa = std::sin(azimuth);
    for (int r = 0; r < rows; ++r) {
      emit(Eigen::Vector3f(static_cast<float>(horizontal[r] * ca),
                           static_cast<float>(horizontal[r] * sa), static_cast<float>(z[r])),
           geom::Rgb8{static_cast<uint8_t>(r), static_cast<uint8_t>(c),
                      static_cast<uint8_t>(r ^ c)});
    }
  }
}

enum class Order { kRings = 0, kColumns = 1 };

struct Scan {
  std::vector<Eigen::Vector3f> points;
  std::vector<geom::Rgb8> colors;
};

const Scan& SphereScan(int64_t n, Order order = Order::kRings) {
  static std::vector<std::pair<std::pair<int64_t, Order>, Scan>> cache;
  for (const auto& [key, scan] : cache) {
    if (key == std::pair(n, order)) return scan;
  }
  cache.clear();  // one scan at a time: the 40M one alone is 600 MB
  Scan scan;
  scan.points.reserve(n + n / 100);
  scan.colors.reserve(n + n / 100);
  const auto emit = [&](const Eigen::Vector3f& p, const geom::Rgb8& c) {
    scan.points.push_back(p);
    scan.colors.push_back(c);
  };
  if (order == Order::kRings) {
    SweepSphere(n, emit);
  } else {
    SweepColumns(n, emit);
  }
  cache.emplace_back(std::pair(n, order), std::move(scan));
  return cache.back().second;
}

// The cube's images, shared by the benchmarks so that they are first touched only once.
std::vector<SplatOutput>& Outputs() {
  static std::vector<SplatOutput> outputs;
  return outputs;
}

void ReportMemory(benchmark::State& state, int64_t points) {
  state.counters["peak_rss_MB"] = PeakRssMegabytes();
  state.counters["images_MB"] = kNumCubeFaces * static_cast<double>(kFaceSize) * kFaceSize *
                                (sizeof(geom::Rgb8) + sizeof(float) + sizeof(int32_t) + 1) /
                                (1024.0 * 1024.0);
  state.counters["points"] = static_cast<double>(points);
}

void BM_CpuSplat20M(benchmark::State& state) {
  const Scan& scan = SphereScan(20'000'000, static_cast<Order>(state.range(1)));
  const std::vector<SplatView> views = CubeMapViews(kFaceSize);
  CpuSplatter splatter(SplatOptions{.threads = static_cast<int>(state.range(0))});
  std::vector<SplatOutput>& outputs = Outputs();
  SplatSummary summary = splatter.Render(scan.points, scan.colors, views, &outputs);  // warm-up
  const double cpu = ProcessCpuSeconds();
  for (auto _ : state) {
    summary = splatter.Render(scan.points, scan.colors, views, &outputs);
    benchmark::DoNotOptimize(outputs.data());
  }
  state.counters["process_cpu_ms"] = 1e3 * (ProcessCpuSeconds() - cpu) / state.iterations();
  state.SetItemsProcessed(state.iterations() * static_cast<int64_t>(scan.points.size()));
  state.counters["threads"] = splatter.threads();
  state.counters["covered"] = static_cast<double>(summary.covered);
  ReportMemory(state, static_cast<int64_t>(scan.points.size()));
}
BENCHMARK(BM_CpuSplat20M)
    ->ArgsProduct({{1, 0}, {0, 1}})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();

void BM_GlSplat20M(benchmark::State& state) {
  const GlContext context = state.range(0) == 0 ? GlContext::kOsMesa : GlContext::kEgl;
  std::unique_ptr<GlSplatter> splatter;
  try {
    splatter = std::make_unique<GlSplatter>(context);
  } catch (const std::runtime_error& error) {
    state.SkipWithError(error.what());
    return;
  }
  const Scan& scan = SphereScan(20'000'000);
  const std::vector<SplatView> views = CubeMapViews(kFaceSize);
  std::vector<SplatOutput>& outputs = Outputs();
  // Warm-up with one point: the framebuffers are allocated and first touched outside the timing.
  splatter->Render(std::span(scan.points).first(1), std::span(scan.colors).first(1), views,
                   &outputs);
  SplatSummary summary;
  const double cpu = ProcessCpuSeconds();
  for (auto _ : state) {
    summary = splatter->Render(scan.points, scan.colors, views, &outputs);
    benchmark::DoNotOptimize(outputs.data());
  }
  state.counters["process_cpu_ms"] = 1e3 * (ProcessCpuSeconds() - cpu) / state.iterations();
  state.SetItemsProcessed(state.iterations() * static_cast<int64_t>(scan.points.size()));
  state.counters["covered"] = static_cast<double>(summary.covered);
  state.SetLabel(splatter->renderer());
  ReportMemory(state, static_cast<int64_t>(scan.points.size()));
}
BENCHMARK(BM_GlSplat20M)
    ->Arg(0)
    ->Arg(1)
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime()
    ->Iterations(1);

void BM_FirstFrame20M(benchmark::State& state) {
  const Scan& scan = SphereScan(20'000'000);
  const std::vector<SplatView> views = CubeMapViews(kFaceSize);
  for (auto _ : state) {
    CpuSplatter splatter;
    std::vector<SplatOutput> outputs;  // fresh images, first touched here
    splatter.Render(scan.points, scan.colors, views, &outputs);
    benchmark::DoNotOptimize(outputs.data());
  }
  state.SetItemsProcessed(state.iterations() * static_cast<int64_t>(scan.points.size()));
  ReportMemory(state, static_cast<int64_t>(scan.points.size()));
}
BENCHMARK(BM_FirstFrame20M)->Unit(benchmark::kMillisecond)->UseRealTime()->Iterations(1);

void BM_NaiveZBuffer20M(benchmark::State& state) {
  const Scan& scan = SphereScan(20'000'000);
  std::vector<SplatProjection> projections;
  for (const SplatView& view : CubeMapViews(kFaceSize)) {
    projections.push_back(SplatProjection::FromView(view, SplatOptions().near_z));
  }
  const size_t face_pixels = static_cast<size_t>(kFaceSize) * kFaceSize;
  std::vector<uint64_t> keys(kNumCubeFaces * face_pixels);
  const double cpu = ProcessCpuSeconds();
  for (auto _ : state) {
    std::fill(keys.begin(), keys.end(), std::numeric_limits<uint64_t>::max());
    for (size_t i = 0; i < scan.points.size(); ++i) {
      for (int f = 0; f < kNumCubeFaces; ++f) {
        int x, y;
        float z;
        if (!projections[f].Project(scan.points[i], &x, &y, &z)) continue;
        uint64_t& key = keys[f * face_pixels + static_cast<size_t>(y) * kFaceSize + x];
        key = std::min(key, (static_cast<uint64_t>(std::bit_cast<uint32_t>(z)) << 32) | i);
      }
    }
    benchmark::DoNotOptimize(keys.data());
  }
  state.counters["process_cpu_ms"] = 1e3 * (ProcessCpuSeconds() - cpu) / state.iterations();
  state.SetItemsProcessed(state.iterations() * static_cast<int64_t>(scan.points.size()));
  ReportMemory(state, static_cast<int64_t>(scan.points.size()));
}
BENCHMARK(BM_NaiveZBuffer20M)->Unit(benchmark::kMillisecond)->UseRealTime();

void BM_FullCube40M(benchmark::State& state) {
  const Scan& scan = SphereScan(40'000'000);
  const std::vector<SplatView> views = CubeMapViews(kFaceSize);
  CpuSplatter splatter;
  std::vector<SplatOutput>& outputs = Outputs();
  splatter.Render(scan.points, scan.colors, views, &outputs);  // warm-up
  HoleFillSummary filled;
  const double cpu = ProcessCpuSeconds();
  double fill_seconds = 0;
  for (auto _ : state) {
    splatter.Render(scan.points, scan.colors, views, &outputs);
    const auto fill_start = std::chrono::steady_clock::now();
    filled = HoleFillSummary();
    for (SplatOutput& output : outputs) {
      const HoleFillSummary face = FillHoles(HoleFillOptions(), &output);
      filled.filled += face.filled;
      filled.empty += face.empty;
    }
    fill_seconds +=
        std::chrono::duration<double>(std::chrono::steady_clock::now() - fill_start).count();
  }
  state.counters["process_cpu_ms"] = 1e3 * (ProcessCpuSeconds() - cpu) / state.iterations();
  state.counters["fill_ms"] = 1e3 * fill_seconds / state.iterations();
  state.SetItemsProcessed(state.iterations() * static_cast<int64_t>(scan.points.size()));
  state.counters["filled"] = static_cast<double>(filled.filled);
  state.counters["empty"] = static_cast<double>(filled.empty);
  ReportMemory(state, static_cast<int64_t>(scan.points.size()));
}
BENCHMARK(BM_FullCube40M)->Unit(benchmark::kMillisecond)->UseRealTime()->Iterations(3);

void BM_Stream100M(benchmark::State& state) {
  constexpr int64_t kPoints = 100'000'000;
  constexpr size_t kChunk = size_t{1} << 22;
  const std::vector<SplatView> views = CubeMapViews(kFaceSize);
  CpuSplatter splatter;
  std::vector<SplatOutput>& outputs = Outputs();
  std::vector<Eigen::Vector3f> points;
  std::vector<geom::Rgb8> colors;
  points.reserve(kChunk);
  colors.reserve(kChunk);
  int64_t added = 0;
  double splat_cpu = 0;
  for (auto _ : state) {
    splatter.Begin(views, &outputs);
    added = 0;
    auto flush = [&] {
      const double cpu = ProcessCpuSeconds();
      splatter.Add(points, colors, added);
      splat_cpu += ProcessCpuSeconds() - cpu;
      added += static_cast<int64_t>(points.size());
      points.clear();
      colors.clear();
    };
    state.PauseTiming();  // making the points is the caller's work, not the splatter's
    SweepSphere(kPoints, [&](const Eigen::Vector3f& p, const geom::Rgb8& c) {
      points.push_back(p);
      colors.push_back(c);
      if (points.size() == kChunk) {
        state.ResumeTiming();
        flush();
        state.PauseTiming();
      }
    });
    state.ResumeTiming();
    flush();
    benchmark::DoNotOptimize(splatter.Finish());
  }
  state.SetItemsProcessed(state.iterations() * added);
  state.counters["process_cpu_ms"] = 1e3 * splat_cpu / state.iterations();
  ReportMemory(state, added);
}
BENCHMARK(BM_Stream100M)->Unit(benchmark::kMillisecond)->UseRealTime()->Iterations(1);

}  // namespace
}  // namespace scanmerge::render
