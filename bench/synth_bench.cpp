// The synth stage on one generated scan: time per scan, Mpts/s (file reading, splatting the six
// cube faces, hole filling and writing the images all counted) and the process's peak RSS, the
// memory figure of issue 9 (a 100M-point scan must go through in 4 GB).
//
// The scan is a PLY (x y z float, red green blue uchar) of a simulated dome scan of a box room,
// written in scan order to $TMPDIR (or /tmp) in chunks, so that generating it costs no memory,
// and reused by later runs. Its size comes from SCANMERGE_SYNTH_BENCH_POINTS (default 4M), the
// face size from the benchmark argument:
//   SCANMERGE_SYNTH_BENCH_POINTS=100000000 bench_synth --benchmark_filter=SynthScan/1024
// The peak RSS counter covers the whole process, which holds nothing else of size.
#include <sys/resource.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include <benchmark/benchmark.h>

#include "geom/point_cloud.h"
#include "pipeline/scan_set.h"
#include "pipeline/synth_stage.h"
#include "render/splatter_factory.h"

namespace scanmerge {
namespace {

namespace fs = std::filesystem;

int64_t BenchPoints() {
  const char* env = std::getenv("SCANMERGE_SYNTH_BENCH_POINTS");
  const int64_t n = env != nullptr ? std::atoll(env) : 4'000'000;
  return std::max<int64_t>(n, 1000);
}

fs::path TempDir() {
  const char* env = std::getenv("TMPDIR");
  return env != nullptr ? fs::path(env) : fs::path("/tmp");
}

// A scanner at (0.5, -0.3, 0) in a 16 x 12 x 6 m room, columns of elevation steps one azimuth
// step after another (as PTX stores them), colours checkered on the walls.
fs::path GenerateScan(int64_t points) {
  const fs::path path = TempDir() / ("scanmerge_synth_bench_" + std::to_string(points) + ".ply");
  if (fs::exists(path)) return path;
  const int64_t rows = std::max<int64_t>(1, static_cast<int64_t>(std::sqrt(points / 2.0)));
  const fs::path partial = path.string() + ".partial";
  std::ofstream out(partial, std::ios::binary);
  out << "ply\nformat binary_little_endian 1.0\nelement vertex " << points
      << "\nproperty float x\nproperty float y\nproperty float z\nproperty uchar red\n"
         "property uchar green\nproperty uchar blue\nend_header\n";
  const Eigen::Vector3f origin(0.5f, -0.3f, 0.0f);
  const Eigen::Vector3f lo(-8.0f, -6.0f, -1.5f), hi(8.0f, 6.0f, 4.5f);
  std::vector<char> buffer;
  buffer.reserve(15 << 20);
  const int64_t cols = (points + rows - 1) / rows;
  for (int64_t i = 0; i < points; ++i) {
    const double azimuth = 2.0 * M_PI * static_cast<double>(i / rows) / cols;
    const double elevation = -0.95 + (M_PI / 2 + 0.95) * static_cast<double>(i % rows) / rows;
    const Eigen::Vector3f d(std::cos(elevation) * std::cos(azimuth),
                            std::cos(elevation) * std::sin(azimuth), std::sin(elevation));
    float t = 1e9f;
    for (int a = 0; a < 3; ++a) {
      if (d[a] > 1e-6f) t = std::min(t, (hi[a] - origin[a]) / d[a]);
      if (d[a] < -1e-6f) t = std::min(t, (lo[a] - origin[a]) / d[a]);
    }
    const Eigen::Vector3f p = t * d;       // in the scan frame
    const Eigen::Vector3f q = origin + p;  // in the room's
    const int checker = (static_cast<int>(std::floor(q.x())) + static_cast<int>(std::floor(q.y())) +
                         static_cast<int>(std::floor(q.z()))) &
                        1;
    const uint8_t rgb[3] = {static_cast<uint8_t>(checker ? 200 : 60),
                            static_cast<uint8_t>(100 + 100 * std::abs(d.z())),
                            static_cast<uint8_t>(checker ? 60 : 180)};
    const char* bytes = reinterpret_cast<const char*>(p.data());
    buffer.insert(buffer.end(), bytes, bytes + 12);
    buffer.insert(buffer.end(), reinterpret_cast<const char*>(rgb),
                  reinterpret_cast<const char*>(rgb) + 3);
    if (buffer.size() >= (15u << 20) || i + 1 == points) {
      out.write(buffer.data(), static_cast<std::streamsize>(buffer.size()));
      buffer.clear();
    }
  }
  out.close();
  fs::rename(partial, path);
  return path;
}

double PeakRssMiB() {
  rusage usage{};
  getrusage(RUSAGE_SELF, &usage);
  return usage.ru_maxrss / 1024.0;  // KiB on Linux
}

void BM_SynthScan(benchmark::State& state) {
  const int face_size = static_cast<int>(state.range(0));
  const int64_t points = BenchPoints();
  pipeline::ScanEntry entry;
  entry.name = "bench";
  entry.points_path = GenerateScan(points);
  const fs::path out = TempDir() / "scanmerge_synth_bench_out";
  pipeline::SynthOptions options;
  options.face_size = face_size;
  render::SplatBackend chosen = render::SplatBackend::kCpu;
  const auto splatter = render::CreateSplatter(render::SplatBackend::kAuto, {}, &chosen);
  double seconds = 0.0;
  for (auto _ : state) {
    const pipeline::SynthScanSummary summary =
        pipeline::SynthesizeScan(entry, geom::Reconstruction(), pipeline::ImageRoles(), face_size,
                                 options, splatter.get(), render::SplatBackendName(chosen), out);
    seconds += summary.seconds;
    benchmark::DoNotOptimize(summary.meta.views.size());
  }
  fs::remove_all(out);
  const double per_scan = seconds / static_cast<double>(state.iterations());
  state.SetLabel(std::string(render::SplatBackendName(chosen)));
  state.counters["points"] = static_cast<double>(points);
  state.counters["s_per_scan"] = per_scan;
  state.counters["Mpts/s"] = points / per_scan * 1e-6;
  state.counters["peak_rss_MiB"] = PeakRssMiB();
  // The images: six faces of RGB + depth + index + mask (12 bytes a pixel).
  const double image_mib = 6.0 * face_size * face_size * 12.0 / (1 << 20);
  state.counters["rss_beyond_images_B_per_pt"] =
      std::max(0.0, (PeakRssMiB() - image_mib) * (1 << 20) / points);
}
BENCHMARK(BM_SynthScan)->Arg(512)->Arg(1024)->Unit(benchmark::kMillisecond)->Iterations(1);

}  // namespace
}  // namespace scanmerge
