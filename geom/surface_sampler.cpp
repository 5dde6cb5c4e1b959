#include "geom/surface_sampler.h"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <exception>
#include <mutex>
#include <string>
#include <thread>

#include "geom/error.h"
#include "geom/mix64.h"

namespace scanmerge::geom {
namespace {

// SplitMix64: small state, fast, and good enough for sample positions; one per patch.
class PatchRandom {
 public:
  PatchRandom(uint64_t seed, uint32_t face, uint32_t index)
      : state_(Mix64(Mix64(seed) ^ (static_cast<uint64_t>(face) << 32 | index))) {}
  double Uniform() {  // [0, 1)
    state_ += 0x9e3779b97f4a7c15ULL;
    return static_cast<double>(Mix64(state_) >> 11) * 0x1.0p-53;
  }

 private:
  uint64_t state_;
};

}  // namespace

void SurfaceSamplerOptions::Check() const {
  if (!(spacing > 0.0) || !std::isfinite(spacing)) {
    throw Error("", "spacing", "must be finite and > 0");
  }
  if (!(patch_size > 0.0) || !std::isfinite(patch_size)) {
    throw Error("", "patch_size", "must be finite and > 0");
  }
}

void SurfaceSamples::clear() {
  xyz.clear();
  face.clear();
  barycentric.clear();
}

SurfaceSampler::SurfaceSampler(const Mesh& mesh, const SurfaceSamplerOptions& options)
    : mesh_(mesh), options_(options) {
  options_.Check();
  if (!mesh.IsConsistent()) throw Error("", "mesh", "inconsistent mesh (an index out of range)");
  const double density = 1.0 / (options_.spacing * options_.spacing);
  for (size_t f = 0; f < mesh.NumFaces(); ++f) {
    const Eigen::Vector3i& t = mesh.triangles[f];
    const Eigen::Vector3d a = mesh.vertices[t[0]].cast<double>();
    const Eigen::Vector3d b = mesh.vertices[t[1]].cast<double>();
    const Eigen::Vector3d c = mesh.vertices[t[2]].cast<double>();
    const double longest = std::max({(b - a).norm(), (c - b).norm(), (a - c).norm()});
    const double area = 0.5 * (b - a).cross(c - a).norm();
    if (!(area > 0.0)) continue;  // degenerate: no surface to sample
    const int n = std::max(1, static_cast<int>(std::ceil(longest / options_.patch_size)));
    const double step = 1.0 / n;
    const double expected = area / (static_cast<double>(n) * n) * density;
    if (expected > 1e9) {
      throw Error("", "spacing", "too fine for the patch size: over 1e9 samples per patch");
    }
    auto add = [&](int i, int j, bool flipped) {
      Patch p;
      p.face = static_cast<uint32_t>(f);
      p.step = step;
      p.flipped = flipped;
      p.corner = flipped ? Eigen::Vector2d((i + 1) * step, (j + 1) * step)
                         : Eigen::Vector2d(i * step, j * step);
      const double s = flipped ? -step : step;
      for (const Eigen::Vector2d& uv : {p.corner, Eigen::Vector2d(p.corner + Eigen::Vector2d(s, 0)),
                                        Eigen::Vector2d(p.corner + Eigen::Vector2d(0, s))}) {
        p.bounds.extend((a + uv.x() * (b - a) + uv.y() * (c - a)).cast<float>());
      }
      patches_.push_back(p);
    };
    const size_t first = patches_.size();
    for (int i = 0; i < n; ++i) {
      for (int j = 0; i + j < n; ++j) {
        add(i, j, false);
        if (i + j < n - 1) add(i, j, true);
      }
    }
    for (size_t k = first; k < patches_.size(); ++k) {
      Patch& p = patches_[k];
      p.index = static_cast<uint32_t>(k - first);
      PatchRandom random(options_.seed, p.face, p.index);
      const double whole = std::floor(expected);
      p.count = static_cast<uint32_t>(whole) + (random.Uniform() < expected - whole ? 1 : 0);
      num_samples_ += p.count;
    }
  }
}

Eigen::Vector3f SurfaceSampler::PatchCenter(size_t patch) const {
  const Patch& p = patches_[patch];
  const double s = p.flipped ? -p.step : p.step;
  const Eigen::Vector2d uv = p.corner + Eigen::Vector2d(s, s) / 3.0;
  const Eigen::Vector3i& t = mesh_.triangles[p.face];
  return ((1 - uv.x() - uv.y()) * mesh_.vertices[t[0]].cast<double>() +
          uv.x() * mesh_.vertices[t[1]].cast<double>() +
          uv.y() * mesh_.vertices[t[2]].cast<double>())
      .cast<float>();
}

void SurfaceSampler::SamplePatch(size_t patch, SurfaceSamples* out) const {
  const Patch& p = patches_[patch];
  const Eigen::Vector3i& t = mesh_.triangles[p.face];
  const Eigen::Vector3d v0 = mesh_.vertices[t[0]].cast<double>();
  const Eigen::Vector3d e1 = mesh_.vertices[t[1]].cast<double>() - v0;
  const Eigen::Vector3d e2 = mesh_.vertices[t[2]].cast<double>() - v0;
  const double s = p.flipped ? -p.step : p.step;
  PatchRandom random(options_.seed, p.face, p.index);
  random.Uniform();  // the draw that rounded the count
  for (uint32_t k = 0; k < p.count; ++k) {
    double x = random.Uniform(), y = random.Uniform();
    if (x + y > 1.0) {  // fold the square's far half onto the triangle
      x = 1.0 - x;
      y = 1.0 - y;
    }
    const double u = p.corner.x() + s * x, v = p.corner.y() + s * y;
    out->xyz.push_back((v0 + u * e1 + v * e2).cast<float>());
    out->face.push_back(p.face);
    out->barycentric.emplace_back(static_cast<float>(u), static_cast<float>(v));
  }
}

void SurfaceSampler::Stream(std::span<const uint32_t> patches, size_t chunk_samples, int threads,
                            const std::function<void(const SurfaceSamples&)>& consume) const {
  for (uint32_t p : patches) {
    if (p >= patches_.size()) {
      throw Error("", "patch " + std::to_string(p),
                  "out of range (" + std::to_string(patches_.size()) + " patches)");
    }
  }
  // Chunk boundaries from the counts alone, so they do not depend on the threads.
  std::vector<size_t> bounds = {0};
  size_t filled = 0;
  for (size_t i = 0; i < patches.size(); ++i) {
    filled += patches_[patches[i]].count;
    if (filled >= std::max<size_t>(1, chunk_samples)) {
      bounds.push_back(i + 1);
      filled = 0;
    }
  }
  if (bounds.back() != patches.size()) bounds.push_back(patches.size());
  const size_t num_chunks = bounds.size() - 1;
  const int workers = std::max(1, threads);
  // A batch of chunks is generated in parallel, then consumed in order.
  const size_t batch = 2 * static_cast<size_t>(workers);
  std::vector<SurfaceSamples> buffers(std::min(batch, num_chunks));
  for (size_t first = 0; first < num_chunks; first += batch) {
    const size_t last = std::min(num_chunks, first + batch);
    std::atomic<size_t> next{first};
    std::exception_ptr error;
    std::mutex mutex;
    auto work = [&] {
      try {
        for (size_t c = next++; c < last; c = next++) {
          SurfaceSamples& out = buffers[c - first];
          out.clear();
          for (size_t i = bounds[c]; i < bounds[c + 1]; ++i) SamplePatch(patches[i], &out);
        }
      } catch (...) {
        std::lock_guard<std::mutex> lock(mutex);
        if (!error) error = std::current_exception();
      }
    };
    std::vector<std::thread> pool;
    for (int w = 1; w < workers && static_cast<size_t>(w) < last - first; ++w) {
      pool.emplace_back(work);
    }
    work();
    for (std::thread& t : pool) t.join();
    if (error) std::rethrow_exception(error);
    for (size_t c = first; c < last; ++c) consume(buffers[c - first]);
  }
}

void SurfaceSampler::StreamAll(size_t chunk_samples, int threads,
                               const std::function<void(const SurfaceSamples&)>& consume) const {
  std::vector<uint32_t> all(patches_.size());
  for (size_t p = 0; p < all.size(); ++p) all[p] = static_cast<uint32_t>(p);
  Stream(all, chunk_samples, threads, consume);
}

}  // namespace scanmerge::geom
