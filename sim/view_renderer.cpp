#include "sim/view_renderer.h"

#include <algorithm>
#include <cmath>
#include <mutex>
#include <stdexcept>
#include <utility>
#include <vector>

#include "render/camera_rays.h"
#include "sim/srgb.h"

namespace scanmerge::sim {
namespace {

// The 32-bit key of a 64-bit noise seed.
uint32_t NoiseKey(uint64_t seed) {
  return Hash(static_cast<uint32_t>(seed) ^ Hash(static_cast<uint32_t>(seed >> 32)));
}

// A standard normal value from a hash of (key, a, b): Box-Muller on two hashed uniforms.
float HashNormal(uint32_t key, uint32_t a, uint32_t b) {
  const uint32_t h1 = Hash(static_cast<int32_t>(a), static_cast<int32_t>(b), key);
  const uint32_t h2 = Hash(h1 ^ 0x9e3779b9u);
  const float u1 = (static_cast<float>(h1 >> 8) + 0.5f) * (1.0f / 16777216.0f);
  const float u2 = static_cast<float>(h2 >> 8) * (1.0f / 16777216.0f);
  return std::sqrt(-2.0f * std::log(u1)) * std::cos(2.0f * static_cast<float>(M_PI) * u2);
}

// Offset along the shadow ray for rays leaving a surface, so they do not hit it again.
constexpr float kSurfaceOffset = 1e-3f;

}  // namespace

struct ViewRenderer::DirectionCache {
  std::mutex mutex;
  std::vector<std::pair<geom::Camera, std::shared_ptr<const render::Image<Eigen::Vector3f>>>>
      entries;
};

void ViewRenderOptions::Check() const {
  if (!(outdoor_exposure > 0) || !(indoor_brightness > 0) || !(shot_noise >= 0) ||
      !(read_noise >= 0) || texture_samples < 1 || texture_samples > kMaxTextureSamples) {
    throw std::invalid_argument("ViewRenderOptions: out of range");
  }
}

ViewRenderer::ViewRenderer(const Scene& scene, const render::RayCaster& caster,
                           const ViewRenderOptions& options)
    : scene_(scene),
      caster_(caster),
      options_(options),
      sun_(scene.lighting.sun_direction.normalized().cast<float>()),
      directions_(std::make_shared<DirectionCache>()) {
  options.Check();
  face_normals_.reserve(scene.mesh.NumFaces());
  for (size_t f = 0; f < scene.mesh.NumFaces(); ++f)
    face_normals_.push_back(scene.mesh.FaceNormal(f).cast<float>());
  const geom::Mesh& mesh = scene.mesh;
  uv_jacobians_.assign(mesh.NumFaces(), Eigen::Matrix<float, 2, 3>::Zero());
  if (mesh.uvs.empty()) return;
  for (size_t f = 0; f < mesh.NumFaces(); ++f) {
    // The plane's points p0 + b1 e1 + b2 e2 carry uv0 + b1 (uv1 - uv0) + b2 (uv2 - uv0); a step dp
    // in it has b = G^-1 E^T dp with G = E^T E.
    const Eigen::Vector3i& t = mesh.triangles[f];
    Eigen::Matrix<float, 3, 2> e;
    e << mesh.vertices[t[1]] - mesh.vertices[t[0]], mesh.vertices[t[2]] - mesh.vertices[t[0]];
    const Eigen::Matrix2f g = e.transpose() * e;
    if (!(std::abs(g.determinant()) > 1e-12f * g.squaredNorm())) continue;  // degenerate: points
    Eigen::Matrix2f uv;
    uv << mesh.uvs[t[1]] - mesh.uvs[t[0]], mesh.uvs[t[2]] - mesh.uvs[t[0]];
    uv_jacobians_[f] = uv * g.inverse() * e.transpose();
  }
}

std::shared_ptr<const render::Image<Eigen::Vector3f>> ViewRenderer::Directions(
    const geom::Camera& camera) const {
  std::lock_guard<std::mutex> lock(directions_->mutex);
  for (const auto& [known, directions] : directions_->entries) {
    if (known.model == camera.model && known.width == camera.width &&
        known.height == camera.height && known.params == camera.params) {
      return directions;
    }
  }
  auto directions =
      std::make_shared<const render::Image<Eigen::Vector3f>>(render::CameraRayDirections(camera));
  directions_->entries.emplace_back(camera, directions);
  return directions;
}

float ViewRenderer::Exposure(bool indoor) const {
  if (!indoor) return options_.outdoor_exposure;
  return options_.outdoor_exposure * options_.indoor_brightness /
         std::max(scene_.lighting.interior_level, 1e-3f);
}

Rgb ViewRenderer::Albedo(int face, float u, float v) const {
  return FilteredAlbedo(face, u, v, Eigen::Vector2f::Zero(), Eigen::Vector2f::Zero(), 1);
}

Rgb ViewRenderer::FilteredAlbedo(int face, float u, float v, const Eigen::Vector2f& duv_dx,
                                 const Eigen::Vector2f& duv_dy, int k) const {
  const geom::Mesh& mesh = scene_.mesh;
  const Eigen::Vector3i& t = mesh.triangles[face];
  const Eigen::Vector2f uv =
      (1.0f - u - v) * mesh.uvs[t[0]] + u * mesh.uvs[t[1]] + v * mesh.uvs[t[2]];
  const Material& material = scene_.materials[mesh.material_ids[face]];
  Rgb sum = Rgb::Zero();
  for (int j = 0; j < k; ++j) {
    const float b = (static_cast<float>(j) + 0.5f) / static_cast<float>(k) - 0.5f;
    for (int i = 0; i < k; ++i) {
      const float a = (static_cast<float>(i) + 0.5f) / static_cast<float>(k) - 0.5f;
      sum += Evaluate(material, uv + a * duv_dx + b * duv_dy);
    }
  }
  return sum / static_cast<float>(k * k);
}

Rgb ViewRenderer::Sky(const Eigen::Vector3f& direction) const {
  const Lighting& light = scene_.lighting;
  // Brighter towards the horizon, as a clear sky is.
  const float up = std::clamp(direction.z(), 0.0f, 1.0f);
  return light.sky_color * (light.sky_intensity * (1.6f - 0.8f * up));
}

Rgb ViewRenderer::Radiance(int face, float u, float v, const Eigen::Vector3f& ray_direction,
                           bool shadowed) const {
  return Shade(face, Albedo(face, u, v), ray_direction, shadowed);
}

Rgb ViewRenderer::Shade(int face, const Rgb& albedo, const Eigen::Vector3f& ray_direction,
                        bool shadowed) const {
  if (scene_.materials[scene_.mesh.material_ids[face]].emissive) return albedo;
  Eigen::Vector3f n = face_normals_[face];
  if (n.dot(ray_direction) > 0) n = -n;
  const Lighting& light = scene_.lighting;
  // Hemisphere ambient: surfaces facing up see more sky.
  const float sky_share = 0.5f + 0.5f * n.z();
  Rgb irradiance = light.sky_color * (light.sky_intensity * (0.35f + 0.65f * sky_share));
  if ((scene_.face_labels[face] & kIndoor) != 0) {
    irradiance *= light.interior_level;
  } else if (!shadowed) {
    irradiance += light.sun_color * (light.sun_intensity * std::max(0.0f, n.dot(sun_)));
  }
  return albedo.cwiseProduct(irradiance);
}

std::vector<uint8_t> ViewRenderer::SunShadows(std::span<const Eigen::Vector3f> points,
                                              std::span<const uint8_t> needed) const {
  std::vector<render::Ray> rays(points.size());
  for (size_t i = 0; i < points.size(); ++i) {
    if (needed[i] == 0) {
      rays[i].t_near = 1.0f;  // an empty segment: reported as not occluded
      rays[i].t_far = 0.0f;
      continue;
    }
    rays[i].origin = points[i] + kSurfaceOffset * sun_;
    rays[i].direction = sun_;
  }
  std::vector<uint8_t> occluded(points.size(), 0);
  caster_.Occluded(rays, occluded);
  for (size_t i = 0; i < points.size(); ++i) occluded[i] &= needed[i];
  return occluded;
}

geom::Rgb8 ViewRenderer::ToSrgb8(const Rgb& exposed) {
  return {SrgbByte(exposed[0]), SrgbByte(exposed[1]), SrgbByte(exposed[2])};
}

RenderedView ViewRenderer::Render(const CapturedView& view, uint64_t seed) const {
  const std::shared_ptr<const render::Image<Eigen::Vector3f>> cached = Directions(view.camera);
  const render::Image<Eigen::Vector3f>& directions = *cached;
  const render::Image<render::Hit> hits =
      render::CastCameraHits(caster_, directions, view.cam_from_world);
  const int w = hits.width, h = hits.height;
  const size_t n = hits.size();
  const Eigen::Quaternionf world_from_cam = view.cam_from_world.rotation.conjugate().cast<float>();
  const Eigen::Vector3f centre = view.cam_from_world.Origin().cast<float>();

  std::vector<Eigen::Vector3f> world_directions(n);
  std::vector<Eigen::Vector3f> points(n);
  std::vector<uint8_t> needs_shadow(n, 0);
  for (size_t i = 0; i < n; ++i) {
    const Eigen::Vector3f& dir = world_directions[i] = world_from_cam * directions.pixels[i];
    const render::Hit& hit = hits.pixels[i];
    if (!hit.valid()) continue;
    points[i] = centre + hit.t * dir;
    needs_shadow[i] = options_.shadows && (scene_.face_labels[hit.prim_id] & kIndoor) == 0;
  }
  const std::vector<uint8_t> shadowed = SunShadows(points, needs_shadow);

  RenderedView out;
  out.rgb = render::Image<geom::Rgb8>(w, h, geom::Rgb8{0, 0, 0});
  out.depth = render::Image<float>(w, h, std::numeric_limits<float>::infinity());
  out.face_id = render::Image<int32_t>(w, h, -1);
  const float exposure = Exposure(view.indoor);
  const float gain = exposure / options_.outdoor_exposure;
  // FNV-1a of the name: std::hash is not the same in every standard library.
  uint32_t name_hash = 2166136261u;
  for (const char ch : view.name) name_hash = (name_hash ^ static_cast<uint8_t>(ch)) * 16777619u;
  const uint32_t view_key = Hash(name_hash);
  const uint32_t noise_key = NoiseKey(seed);
  const int k = options_.texture_samples;
  // The step to the next pixel's ray where it meets the plane of the face hit; the way back at the
  // last column or row. Zero where that ray misses the plane (the footprint is then a point).
  auto footprint_step = [&](size_t i, size_t next, float sign, int face) -> Eigen::Vector2f {
    const Eigen::Vector3f& normal = face_normals_[face];
    const Eigen::Vector3f& d = world_directions[next];
    const float reach = normal.dot(points[i] - centre), slant = normal.dot(d);
    if (!(std::abs(slant) > 1e-6f) || !(reach / slant > 0.0f)) return Eigen::Vector2f::Zero();
    return sign * (uv_jacobians_[face] * (centre + (reach / slant) * d - points[i]));
  };
  for (size_t i = 0; i < n; ++i) {
    const render::Hit& hit = hits.pixels[i];
    const Eigen::Vector3f& dir = world_directions[i];
    Rgb radiance;
    if (hit.valid()) {
      const int face = static_cast<int>(hit.prim_id);
      Rgb albedo;
      if (k == 1) {
        albedo = Albedo(face, hit.u, hit.v);
      } else {
        const int x = static_cast<int>(i % w), y = static_cast<int>(i / w);
        const Eigen::Vector2f duv_dx = w > 1 ? (x + 1 < w ? footprint_step(i, i + 1, 1.0f, face)
                                                          : footprint_step(i, i - 1, -1.0f, face))
                                             : Eigen::Vector2f::Zero();
        const Eigen::Vector2f duv_dy = h > 1 ? (y + 1 < h ? footprint_step(i, i + w, 1.0f, face)
                                                          : footprint_step(i, i - w, -1.0f, face))
                                             : Eigen::Vector2f::Zero();
        albedo = FilteredAlbedo(face, hit.u, hit.v, duv_dx, duv_dy, k);
      }
      radiance = Shade(face, albedo, dir, shadowed[i] != 0);
      out.depth.pixels[i] = hit.t * directions.pixels[i].z();
      out.face_id.pixels[i] = static_cast<int32_t>(hit.prim_id);
    } else {
      radiance = Sky(dir);
    }
    Rgb value = exposure * radiance;
    for (int c = 0; c < 3; ++c) {
      const float signal = std::max(value[c], 0.0f);
      const float sigma = std::sqrt(options_.shot_noise * options_.shot_noise * signal * gain +
                                    options_.read_noise * options_.read_noise * gain * gain);
      value[c] += sigma * HashNormal(noise_key, view_key, static_cast<uint32_t>(i * 3 + c));
    }
    out.rgb.pixels[i] = ToSrgb8(value);
  }
  return out;
}

}  // namespace scanmerge::sim
