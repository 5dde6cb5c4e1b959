// Ray casting against triangle meshes with Embree 3, over batches of rays. Embree stays behind a
// pimpl: this header names none of its types, so users of render/ need no Embree headers.
#pragma once

#include <cstddef>
#include <cstdint>
#include <functional>
#include <limits>
#include <memory>
#include <span>

#include <Eigen/Core>

#include "geom/mesh.h"

namespace scanmerge::render {

// A ray segment origin + t * direction, t in [t_near, t_far]. The direction need not be unit; t is
// measured in multiples of it. A ray with a non-finite origin or direction, a zero direction,
// t_near < 0 or t_near > t_far (NaN included) is invalid and reported as a miss.
struct Ray {
  Eigen::Vector3f origin = Eigen::Vector3f::Zero();
  Eigen::Vector3f direction = Eigen::Vector3f::UnitZ();
  float t_near = 0.0f;
  float t_far = std::numeric_limits<float>::infinity();
};

// The nearest hit of a ray. The hit point is origin + t * direction, and on the triangle (a, b, c)
// it is (1 - u - v) a + u b + v c. `normal` is the face's unit geometric normal by the right-hand
// rule (as geom::Mesh::FaceNormal), whichever side the ray came from.
struct Hit {
  static constexpr uint32_t kInvalid = 0xFFFFFFFFu;

  float t = std::numeric_limits<float>::infinity();
  uint32_t geom_id = kInvalid;
  uint32_t prim_id = kInvalid;
  float u = 0.0f;
  float v = 0.0f;
  Eigen::Vector3f normal = Eigen::Vector3f::Zero();

  bool valid() const { return geom_id != kInvalid; }
};

// Camera rays share origins and run in near-parallel bundles; Embree traverses such packets
// together.
enum class RayCoherence { kIncoherent, kCoherent };

struct RayCasterOptions {
  // Threads for queries over a batch; 0 uses every hardware thread. Results do not depend on it.
  int threads = 0;

  // Throws std::invalid_argument when threads < 0.
  void Check() const;
};

// Builds one BVH over several meshes, each with its own geometry id (0, 1, ... in the order added),
// and answers batches of rays with Embree's 16-wide packets, over `threads` threads. Const calls
// may run concurrently from any number of threads; AddMesh and Commit may not run beside anything
// else.
class RayCaster {
 public:
  explicit RayCaster(const RayCasterOptions& options = {});
  // Adds every mesh (geometry ids 0..n-1) and commits.
  explicit RayCaster(std::span<const geom::Mesh> meshes, const RayCasterOptions& options = {});
  ~RayCaster();
  // A moved-from caster may only be destroyed or assigned to.
  RayCaster(RayCaster&&) noexcept;
  RayCaster& operator=(RayCaster&&) noexcept;
  RayCaster(const RayCaster&) = delete;
  RayCaster& operator=(const RayCaster&) = delete;

  // Copies the mesh's vertices and triangles and returns its geometry id. An empty mesh gets an id
  // too and is never hit. Throws std::invalid_argument for a vertex index out of range or a
  // non-finite vertex. The scene must be committed again before the next query.
  uint32_t AddMesh(const geom::Mesh& mesh);
  // Builds the BVH. Throws std::runtime_error when Embree fails (out of memory, say).
  void Commit();

  // hits[i] is the nearest hit of rays[i] in [t_near, t_far]; both spans are equally long. Throws
  // std::invalid_argument for unequal lengths and std::logic_error before Commit().
  void Intersect(std::span<const Ray> rays, std::span<Hit> hits,
                 RayCoherence coherence = RayCoherence::kIncoherent) const;
  // Intersect for rays made and consumed block by block, so that no caller holds a whole image of
  // rays: make(first, rays) sets rays[i], which arrive as Ray{}, to ray first + i; then take(first,
  // rays, hits) receives them with their hits. Both run concurrently on the caster's threads for
  // disjoint blocks and must be safe to run so; the first exception either throws is rethrown here
  // once the threads have stopped.
  using RayMaker = std::function<void(size_t first, std::span<Ray> rays)>;
  using HitTaker =
      std::function<void(size_t first, std::span<const Ray> rays, std::span<const Hit> hits)>;
  void IntersectStream(size_t num_rays, const RayMaker& make, const HitTaker& take,
                       RayCoherence coherence = RayCoherence::kIncoherent) const;
  // occluded[i] is 1 when rays[i] hits anything in [t_near, t_far], else 0; faster than Intersect.
  void Occluded(std::span<const Ray> rays, std::span<uint8_t> occluded,
                RayCoherence coherence = RayCoherence::kIncoherent) const;

  uint32_t NumGeometries() const { return num_geometries_; }
  uint64_t NumTriangles() const { return num_triangles_; }
  int threads() const { return threads_; }

 private:
  struct Impl;
  void CheckCommitted() const;
  void CheckReady(size_t num_rays, size_t num_outputs) const;

  std::unique_ptr<Impl> impl_;
  int threads_ = 1;
  uint32_t num_geometries_ = 0;
  uint64_t num_triangles_ = 0;
  bool committed_ = false;
};

}  // namespace scanmerge::render
