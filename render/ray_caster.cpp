#include "render/ray_caster.h"

#include <algorithm>
#include <array>
#include <atomic>
#include <exception>
#include <mutex>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include <embree3/rtcore.h>

#include "render/parallel.h"

namespace scanmerge::render {
namespace {

constexpr int kPacket = 16;
// Rays per task: big enough that a task outweighs the atomic counter, small enough to balance 2..64
// threads. A multiple of kPacket, so that packets start at the same rays at any thread count.
constexpr size_t kBlock = 64 * kPacket;

// Runs body(begin, end) over the blocks [k * kBlock, (k + 1) * kBlock) of [0, n) on up to `threads`
// threads. Which rays share a packet depends on the block bounds alone, never on the thread count,
// so the results are the same at any thread count. The first exception of a body stops the handing
// out of blocks and is rethrown once every thread has finished.
template <typename Body>
void ParallelForBlocks(size_t n, int threads, const Body& body) {
  const size_t num_blocks = (n + kBlock - 1) / kBlock;
  const size_t workers = std::min(static_cast<size_t>(threads), num_blocks);
  std::atomic<size_t> next{0};
  std::mutex error_mutex;
  std::exception_ptr error;
  auto work = [&] {
    for (size_t b = next.fetch_add(1); b < num_blocks; b = next.fetch_add(1)) {
      try {
        body(b * kBlock, std::min(n, (b + 1) * kBlock));
      } catch (...) {
        std::lock_guard lock(error_mutex);
        if (!error) error = std::current_exception();
        next = num_blocks;
      }
    }
  };
  if (workers <= 1) {
    work();
  } else {
    std::vector<std::jthread> pool;
    pool.reserve(workers - 1);
    for (size_t i = 0; i + 1 < workers; ++i) pool.emplace_back(work);
    work();
  }  // the pool joins here
  if (error) std::rethrow_exception(error);
}

bool IsValid(const Ray& ray) {
  return ray.origin.allFinite() && ray.direction.allFinite() &&
         ray.direction.squaredNorm() > 0.0f && ray.t_near >= 0.0f && ray.t_near <= ray.t_far;
}

// Fills lanes [0, count) of a packet from rays; invalid rays and the unused lanes are switched off.
template <typename Ray16>
void FillPacket(const Ray* rays, int count, Ray16* packet, int* valid) {
  for (int k = 0; k < kPacket; ++k) {
    const bool on = k < count && IsValid(rays[k]);
    const Ray ray = on ? rays[k] : Ray{};
    valid[k] = on ? -1 : 0;
    packet->org_x[k] = ray.origin.x();
    packet->org_y[k] = ray.origin.y();
    packet->org_z[k] = ray.origin.z();
    packet->dir_x[k] = ray.direction.x();
    packet->dir_y[k] = ray.direction.y();
    packet->dir_z[k] = ray.direction.z();
    packet->tnear[k] = ray.t_near;
    packet->tfar[k] = ray.t_far;
    packet->time[k] = 0.0f;
    // Debian builds Embree with EMBREE_RAY_MASK on: a ray hits a geometry only where ray and
    // geometry masks share a bit, so a zero mask would miss everything.
    packet->mask[k] = 0xFFFFFFFFu;
    packet->id[k] = static_cast<unsigned>(k);
    packet->flags[k] = 0;
  }
}

RTCIntersectContext MakeContext(RayCoherence coherence) {
  RTCIntersectContext context;
  rtcInitIntersectContext(&context);
  context.flags = coherence == RayCoherence::kCoherent ? RTC_INTERSECT_CONTEXT_FLAG_COHERENT
                                                       : RTC_INTERSECT_CONTEXT_FLAG_INCOHERENT;
  return context;
}

bool AnyValid(const int* valid) {
  return std::any_of(valid, valid + kPacket, [](int v) { return v != 0; });
}

// The nearest hits of rays[0, count), 16 at a time.
void IntersectRays(RTCScene scene, RayCoherence coherence, const Ray* rays, size_t count,
                   Hit* hits) {
  RTCIntersectContext context = MakeContext(coherence);
  RTCRayHit16 packet;
  alignas(64) int valid[kPacket];
  for (size_t first = 0; first < count; first += kPacket) {
    const int lanes = static_cast<int>(std::min<size_t>(kPacket, count - first));
    FillPacket(rays + first, lanes, &packet.ray, valid);
    for (int k = 0; k < kPacket; ++k) {
      packet.hit.geomID[k] = RTC_INVALID_GEOMETRY_ID;
      packet.hit.instID[0][k] = RTC_INVALID_GEOMETRY_ID;
    }
    if (AnyValid(valid)) rtcIntersect16(valid, scene, &context, &packet);
    for (int k = 0; k < lanes; ++k) {
      Hit& hit = hits[first + k];
      hit = Hit{};
      if (valid[k] == 0 || packet.hit.geomID[k] == RTC_INVALID_GEOMETRY_ID) continue;
      hit.t = packet.ray.tfar[k];
      hit.geom_id = packet.hit.geomID[k];
      hit.prim_id = packet.hit.primID[k];
      hit.u = packet.hit.u[k];
      hit.v = packet.hit.v[k];
      // Embree's Ng is (b - a) x (c - a), unscaled; Eigen leaves a zero vector zero.
      hit.normal =
          Eigen::Vector3f(packet.hit.Ng_x[k], packet.hit.Ng_y[k], packet.hit.Ng_z[k]).normalized();
    }
  }
}

}  // namespace

void RayCasterOptions::Check() const {
  if (threads < 0) throw std::invalid_argument("RayCasterOptions: threads must be >= 0");
}

struct RayCaster::Impl {
  RTCDevice device = nullptr;
  RTCScene scene = nullptr;
  std::mutex error_mutex;
  std::string error;  // the first message Embree reported since the last check

  ~Impl() {
    if (scene != nullptr) rtcReleaseScene(scene);
    if (device != nullptr) rtcReleaseDevice(device);
  }

  static void OnError(void* user, RTCError, const char* message) {
    auto* impl = static_cast<Impl*>(user);
    std::lock_guard lock(impl->error_mutex);
    if (impl->error.empty()) impl->error = message != nullptr ? message : "unknown error";
  }

  void ThrowOnError(const char* what) {
    const RTCError code = rtcGetDeviceError(device);
    std::lock_guard lock(error_mutex);
    if (code == RTC_ERROR_NONE && error.empty()) return;
    const std::string message = error.empty() ? "error code " + std::to_string(code) : error;
    error.clear();
    throw std::runtime_error(std::string("Embree: ") + what + ": " + message);
  }
};

RayCaster::RayCaster(const RayCasterOptions& options) : impl_(std::make_unique<Impl>()) {
  options.Check();
  threads_ = ResolveThreads(options.threads);
  impl_->device = rtcNewDevice(nullptr);
  if (impl_->device == nullptr) {
    throw std::runtime_error("Embree: cannot create a device (error code " +
                             std::to_string(rtcGetDeviceError(nullptr)) + ")");
  }
  rtcSetDeviceErrorFunction(impl_->device, &Impl::OnError, impl_.get());
  impl_->scene = rtcNewScene(impl_->device);
  // Robust traversal is watertight: rays through shared edges and vertices hit one of the faces
  // instead of slipping through, which the known-answer depth tests and the planner's closed meshes
  // rely on.
  rtcSetSceneFlags(impl_->scene, RTC_SCENE_FLAG_ROBUST);
  // MEDIUM, not HIGH: HIGH adds spatial splits, the one builder Embree left nondeterministic across
  // multi-threaded builds when it fixed the others (embree issue #20); another BVH can pick another
  // face on a shared edge. MEDIUM builds the same BVH every time, so the same input gives the same
  // bytes; on the 1M-triangle scene of bench/ray_caster_bench.cpp, HIGH traced no faster.
  rtcSetSceneBuildQuality(impl_->scene, RTC_BUILD_QUALITY_MEDIUM);
  impl_->ThrowOnError("creating the scene");
}

RayCaster::RayCaster(std::span<const geom::Mesh> meshes, const RayCasterOptions& options)
    : RayCaster(options) {
  for (const geom::Mesh& mesh : meshes) AddMesh(mesh);
  Commit();
}

RayCaster::~RayCaster() = default;
RayCaster::RayCaster(RayCaster&&) noexcept = default;
RayCaster& RayCaster::operator=(RayCaster&&) noexcept = default;

uint32_t RayCaster::AddMesh(const geom::Mesh& mesh) {
  const uint32_t id = num_geometries_;
  const std::string name = "RayCaster::AddMesh (geometry " + std::to_string(id) + "): ";
  const size_t nv = mesh.vertices.size();
  if (nv > std::numeric_limits<uint32_t>::max() || mesh.triangles.size() > Hit::kInvalid) {
    throw std::invalid_argument(name + "more than 2^32 - 1 vertices or faces");
  }
  for (size_t i = 0; i < nv; ++i) {
    if (!mesh.vertices[i].allFinite()) {
      throw std::invalid_argument(name + "vertex " + std::to_string(i) + " is not finite");
    }
  }
  for (size_t f = 0; f < mesh.triangles.size(); ++f) {
    for (int k = 0; k < 3; ++k) {
      const int index = mesh.triangles[f][k];
      if (index < 0 || static_cast<size_t>(index) >= nv) {
        throw std::invalid_argument(name + "face " + std::to_string(f) + " names vertex " +
                                    std::to_string(index) + " of " + std::to_string(nv));
      }
    }
  }
  committed_ = false;
  ++num_geometries_;
  if (mesh.triangles.empty()) return id;

  RTCGeometry geometry = rtcNewGeometry(impl_->device, RTC_GEOMETRY_TYPE_TRIANGLE);
  auto* vertices = static_cast<float*>(rtcSetNewGeometryBuffer(
      geometry, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3, 3 * sizeof(float), nv));
  auto* indices = static_cast<unsigned*>(
      rtcSetNewGeometryBuffer(geometry, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3,
                              3 * sizeof(unsigned), mesh.triangles.size()));
  if (vertices == nullptr || indices == nullptr) {
    rtcReleaseGeometry(geometry);
    impl_->ThrowOnError("allocating the mesh buffers");
    throw std::runtime_error("Embree: cannot allocate the mesh buffers");
  }
  for (size_t i = 0; i < nv; ++i) {
    for (int k = 0; k < 3; ++k) vertices[3 * i + k] = mesh.vertices[i][k];
  }
  for (size_t f = 0; f < mesh.triangles.size(); ++f) {
    for (int k = 0; k < 3; ++k) indices[3 * f + k] = static_cast<unsigned>(mesh.triangles[f][k]);
  }
  rtcCommitGeometry(geometry);
  rtcAttachGeometryByID(impl_->scene, geometry, id);
  rtcReleaseGeometry(geometry);  // the scene holds it now
  impl_->ThrowOnError("adding a mesh");
  num_triangles_ += mesh.triangles.size();
  return id;
}

void RayCaster::Commit() {
  rtcCommitScene(impl_->scene);
  impl_->ThrowOnError("building the BVH");
  committed_ = true;
}

void RayCaster::CheckCommitted() const {
  if (!committed_) throw std::logic_error("RayCaster: Commit() must come before casting rays");
}

void RayCaster::CheckReady(size_t num_rays, size_t num_outputs) const {
  if (num_rays != num_outputs) {
    throw std::invalid_argument("RayCaster: " + std::to_string(num_rays) + " rays but " +
                                std::to_string(num_outputs) + " outputs");
  }
  CheckCommitted();
}

void RayCaster::Intersect(std::span<const Ray> rays, std::span<Hit> hits,
                          RayCoherence coherence) const {
  CheckReady(rays.size(), hits.size());
  ParallelForBlocks(rays.size(), threads_, [&](size_t begin, size_t end) {
    IntersectRays(impl_->scene, coherence, &rays[begin], end - begin, &hits[begin]);
  });
}

void RayCaster::IntersectStream(size_t num_rays, const RayMaker& make, const HitTaker& take,
                                RayCoherence coherence) const {
  CheckCommitted();
  ParallelForBlocks(num_rays, threads_, [&](size_t begin, size_t end) {
    // 64 KiB on the stack: no allocation, however many rays stream through.
    std::array<Ray, kBlock> rays;
    std::array<Hit, kBlock> hits;
    const size_t count = end - begin;
    make(begin, std::span(rays.data(), count));
    IntersectRays(impl_->scene, coherence, rays.data(), count, hits.data());
    take(begin, std::span<const Ray>(rays.data(), count), std::span<const Hit>(hits.data(), count));
  });
}

void RayCaster::Occluded(std::span<const Ray> rays, std::span<uint8_t> occluded,
                         RayCoherence coherence) const {
  CheckReady(rays.size(), occluded.size());
  ParallelForBlocks(rays.size(), threads_, [&](size_t begin, size_t end) {
    RTCIntersectContext context = MakeContext(coherence);
    RTCRay16 packet;
    alignas(64) int valid[kPacket];
    for (size_t first = begin; first < end; first += kPacket) {
      const int lanes = static_cast<int>(std::min<size_t>(kPacket, end - first));
      FillPacket(&rays[first], lanes, &packet, valid);
      if (AnyValid(valid)) rtcOccluded16(valid, impl_->scene, &context, &packet);
      // Embree marks an occluded ray by setting tfar to -inf.
      for (int k = 0; k < lanes; ++k) {
        occluded[first + k] =
            valid[k] != 0 && packet.tfar[k] == -std::numeric_limits<float>::infinity();
      }
    }
  });
}

}  // namespace scanmerge::render
