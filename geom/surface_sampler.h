// Area-uniform random samples of a triangle mesh's surface, as a deterministic stream: the dense
// ground-truth cloud of the evaluation (Tanks and Temples samples its GT this densely) is ~1e9
// points on the `small` world, far too many to hold or store, so it is regenerated from the mesh,
// the spacing and a seed wherever it is needed, a piece at a time.
//
// Every face is cut into n x n congruent sub-triangles ("patches", n = ceil(longest edge /
// patch_size)), and every patch draws its own samples from a generator seeded by (seed, face,
// patch): about area / spacing^2 of them (the integer part, plus one with the probability of the
// fraction), uniform on the patch. A patch's samples therefore do not depend on which other
// patches are sampled, in which order or on how many threads, and a region of the surface costs
// only the patches whose bounds touch it.
#pragma once

#include <cstdint>
#include <functional>
#include <span>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "geom/mesh.h"

namespace scanmerge::geom {

struct SurfaceSamplerOptions {
  double spacing = 0.0025;  // metres; expected samples per m^2 = 1 / spacing^2
  uint64_t seed = 1;
  double patch_size = 0.25;  // longest patch edge (metres): the unit of work and of culling
  void Check() const;
};

// Samples in stream order, one entry per sample in each vector.
struct SurfaceSamples {
  std::vector<Eigen::Vector3f> xyz;
  std::vector<uint32_t> face;
  // (u, v) of the sample on its face: xyz = (1 - u - v) v0 + u v1 + v v2, for colouring by UVs.
  std::vector<Eigen::Vector2f> barycentric;
  size_t size() const { return xyz.size(); }
  void clear();
};

class SurfaceSampler {
 public:
  // Keeps a reference to `mesh`, which must outlive the sampler. Throws scanmerge::Error for bad
  // options or an inconsistent mesh.
  SurfaceSampler(const Mesh& mesh, const SurfaceSamplerOptions& options);

  const Mesh& mesh() const { return mesh_; }
  const SurfaceSamplerOptions& options() const { return options_; }
  size_t NumPatches() const { return patches_.size(); }
  // The exact number of samples of every patch together (each patch's count is drawn up front).
  uint64_t NumSamples() const { return num_samples_; }
  uint32_t PatchSamples(size_t patch) const { return patches_[patch].count; }
  uint32_t PatchFace(size_t patch) const { return patches_[patch].face; }
  const Eigen::AlignedBox3f& PatchBounds(size_t patch) const { return patches_[patch].bounds; }
  Eigen::Vector3f PatchCenter(size_t patch) const;

  // Appends the samples of `patch` to `out`.
  void SamplePatch(size_t patch, SurfaceSamples* out) const;

  // The samples of `patches` (in that order), handed to `consume` in chunks of whole patches of
  // about `chunk_samples` each (a patch larger than that is a chunk of its own), in order, on the
  // calling thread; `threads` workers generate the chunks ahead. The concatenated stream is the
  // same for any chunk size and thread count, and the chunks are the same for any thread count.
  void Stream(std::span<const uint32_t> patches, size_t chunk_samples, int threads,
              const std::function<void(const SurfaceSamples&)>& consume) const;
  // Stream over every patch, in patch order.
  void StreamAll(size_t chunk_samples, int threads,
                 const std::function<void(const SurfaceSamples&)>& consume) const;

 private:
  struct Patch {
    Eigen::AlignedBox3f bounds;
    Eigen::Vector2d corner;  // (u, v) of the patch's first corner on its face
    double step = 1.0;       // 1 / n: the patch's legs along u and v
    uint32_t face = 0;
    uint32_t index = 0;  // within its face: seeds its generator
    uint32_t count = 0;
    bool flipped = false;  // the corner's legs point along -u and -v (the inverted sub-triangles)
  };

  const Mesh& mesh_;
  SurfaceSamplerOptions options_;
  std::vector<Patch> patches_;
  uint64_t num_samples_ = 0;
};

}  // namespace scanmerge::geom
