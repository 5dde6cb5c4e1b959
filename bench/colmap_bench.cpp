// Binary COLMAP model read speed on a synthetic model of 500 images, 200k points and 1M
// observations, written once into a temporary folder (so the files are in the page cache: this
// measures parsing and validation, not the disk).
#include <unistd.h>

#include <algorithm>
#include <filesystem>
#include <random>
#include <string>

#include <benchmark/benchmark.h>

#include "geom/colmap_io.h"

namespace scanmerge::geom {
namespace {

constexpr int kImages = 500;
constexpr int kPoints = 200'000;
constexpr int kTrackLength = 5;            // 1M observations in all
constexpr int kUnmatchedPerImage = 1'000;  // 2D points without a 3D point, as real models have

Reconstruction MakeModel() {
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> uniform(-1.0, 1.0);
  Reconstruction model;
  model.cameras.Add(1, Camera::Pinhole(1, 4000, 3000, 3000, 3000, 2000, 1500));
  auto pixel = [&] {
    return Eigen::Vector2d(2000 + 2000 * uniform(rng), 1500 + 1500 * uniform(rng));
  };
  for (uint32_t id = 1; id <= kImages; ++id) {
    Image image;
    image.image_id = id;
    image.camera_id = 1;
    image.name = "images/" + std::to_string(id) + ".jpg";
    image.cam_from_world =
        Rigid3(Eigen::Quaterniond(uniform(rng), uniform(rng), uniform(rng), uniform(rng)),
               Eigen::Vector3d(uniform(rng), uniform(rng), uniform(rng)));
    for (int j = 0; j < kUnmatchedPerImage; ++j)
      image.points2D.push_back({pixel(), kInvalidPoint3DId});
    model.images.Add(id, std::move(image));
  }
  std::uniform_int_distribution<uint32_t> any_image(1, kImages);
  for (uint64_t id = 1; id <= kPoints; ++id) {
    Point3D point;
    point.point3D_id = id;
    point.xyz = 50 * Eigen::Vector3d(uniform(rng), uniform(rng), uniform(rng));
    point.rgb = {static_cast<uint8_t>(rng()), static_cast<uint8_t>(rng()),
                 static_cast<uint8_t>(rng())};
    point.error = 0.5 + 0.5 * uniform(rng);
    while (point.track.size() < kTrackLength) {
      const uint32_t image_id = any_image(rng);
      const auto same = [&](const TrackElement& e) { return e.image_id == image_id; };
      if (std::any_of(point.track.begin(), point.track.end(), same)) continue;
      Image* image = model.images.Find(image_id);
      image->points2D.push_back({pixel(), id});
      point.track.push_back({image_id, static_cast<uint32_t>(image->points2D.size() - 1)});
    }
    model.points3D.Add(id, std::move(point));
  }
  return model;
}

// The model's files, made once and removed at exit.
class ModelFiles {
 public:
  ModelFiles()
      : dir_(std::filesystem::temp_directory_path() /
             ("scanmerge_colmap_bench." + std::to_string(::getpid()))) {
    const Reconstruction model = MakeModel();
    observations_ = model.NumObservations();
    WriteColmapBinary(model, dir_.string());
    for (const char* name : {"cameras.bin", "images.bin", "points3D.bin"}) {
      bytes_ += std::filesystem::file_size(dir_ / name);
    }
  }
  ~ModelFiles() {
    std::error_code ec;
    std::filesystem::remove_all(dir_, ec);
  }
  ModelFiles(const ModelFiles&) = delete;
  ModelFiles& operator=(const ModelFiles&) = delete;

  std::string dir() const { return dir_.string(); }
  uint64_t bytes() const { return bytes_; }
  size_t observations() const { return observations_; }

 private:
  std::filesystem::path dir_;
  uint64_t bytes_ = 0;
  size_t observations_ = 0;
};

const ModelFiles& Files() {
  static const ModelFiles files;
  return files;
}

void BM_ReadColmapBinary(benchmark::State& state) {
  const ModelFiles& files = Files();
  for (auto _ : state) {
    Reconstruction model = ReadColmapBinary(files.dir());
    benchmark::DoNotOptimize(model);
    state.PauseTiming();  // freeing the model is not reading it
    model = Reconstruction();
    state.ResumeTiming();
  }
  using benchmark::Counter;
  // Rates print as "MB=.../s" and "observations=.../s".
  state.counters["file_MB"] = Counter(static_cast<double>(files.bytes()) / 1e6);
  state.counters["MB"] =
      Counter(static_cast<double>(files.bytes()) / 1e6, Counter::kIsIterationInvariantRate);
  state.counters["observations"] =
      Counter(static_cast<double>(files.observations()), Counter::kIsIterationInvariantRate);
}
BENCHMARK(BM_ReadColmapBinary)->Unit(benchmark::kMillisecond)->MinTime(2.0);

}  // namespace
}  // namespace scanmerge::geom
