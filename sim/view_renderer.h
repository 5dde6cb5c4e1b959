// The synthetic world's camera: Embree casts the rays, the scene's procedural materials give the
// albedo, the sun (with shadows) and the sky light it outdoors, a dim ambient level indoors; the
// photographer's exposure and the sensor's noise make the image. Deterministic for a seed at any
// thread count: noise is a hash of (seed, view, pixel), not a stream.
#pragma once

#include <cstdint>
#include <memory>
#include <vector>

#include "render/image.h"
#include "render/ray_caster.h"
#include "sim/rigs.h"
#include "sim/scene.h"

namespace scanmerge::sim {

struct ViewRenderOptions {
  // Exposure: scene radiance times this is the pixel value before tone mapping (1 = the sun on
  // white).
  float outdoor_exposure = 1.6f;
  // Indoors the photographer exposes longer, but not fully: interiors stay darker than the
  // courtyard. The gain over the outdoor exposure is indoor_brightness / interior_level.
  float indoor_brightness = 0.45f;
  // Sensor noise in linear units at outdoor exposure: shot noise scales with sqrt(signal), read
  // noise is constant; both grow with the exposure gain (higher ISO indoors).
  float shot_noise = 0.012f;
  float read_noise = 0.003f;
  bool shadows = true;
  // k x k texture samples spread over the pixel's footprint on the hit face's plane, so that a
  // pixel integrates the surface as a sensor does; 1 samples the pixel's centre alone (the worlds
  // the tests and the README figures were made with). Point-sampled, a texture's fine grain aliases
  // differently in every view and SIFT finds keypoints in that aliasing that no other image
  // repeats: on `small`, 2 gives an SfM of 46,956 points (2.85 observations each) where 1 gives
  // 28,852 (2.62), for a fifth more render time.
  int texture_samples = 1;
  static constexpr int kMaxTextureSamples = 16;
  void Check() const;
};

struct RenderedView {
  render::Image<geom::Rgb8> rgb;
  render::Image<float> depth;      // z-depth in the camera frame, +inf where the sky was seen
  render::Image<int32_t> face_id;  // -1 for the sky
};

class ViewRenderer {
 public:
  // The caster must hold the scene's mesh as its geometry 0.
  ViewRenderer(const Scene& scene, const render::RayCaster& caster,
               const ViewRenderOptions& options = {});

  // Safe to call from several threads at once.
  RenderedView Render(const CapturedView& view, uint64_t seed) const;

  // Linear radiance leaving face `face` at barycentrics (u, v) towards a viewer along
  // `ray_direction` (world frame); `shadowed` says whether the sun is hidden there. Exposed for the
  // laser scanner's colour camera, which sees the same surfaces.
  Rgb Radiance(int face, float u, float v, const Eigen::Vector3f& ray_direction,
               bool shadowed) const;
  // The albedo at a hit (for the scanner's intensity channel).
  Rgb Albedo(int face, float u, float v) const;
  // The mean albedo over a pixel footprint on the face's plane: uv at `k x k` points of the
  // parallelogram uv + a duv_dx + b duv_dy, a and b in (-1/2, 1/2).
  Rgb FilteredAlbedo(int face, float u, float v, const Eigen::Vector2f& duv_dx,
                     const Eigen::Vector2f& duv_dy, int k) const;
  // Exposure gain for a camera indoors or outdoors.
  float Exposure(bool indoor) const;
  // Sky radiance along a world direction.
  Rgb Sky(const Eigen::Vector3f& direction) const;
  // Rays from hit points towards the sun: 1 where the sun is hidden. Points with no hit get 0.
  std::vector<uint8_t> SunShadows(std::span<const Eigen::Vector3f> points,
                                  std::span<const uint8_t> needed) const;

  // Tone maps exposed linear radiance to 8-bit sRGB.
  static geom::Rgb8 ToSrgb8(const Rgb& exposed);

  const Scene& scene() const { return scene_; }
  const render::RayCaster& caster() const { return caster_; }

 private:
  struct DirectionCache;
  // Radiance of albedo `albedo` on face `face` (Radiance without the texture lookup).
  Rgb Shade(int face, const Rgb& albedo, const Eigen::Vector3f& ray_direction, bool shadowed) const;
  // The camera-frame viewing directions of a camera's pixels, made once per set of intrinsics (a
  // rig's images share theirs).
  std::shared_ptr<const render::Image<Eigen::Vector3f>> Directions(
      const geom::Camera& camera) const;

  const Scene& scene_;
  const render::RayCaster& caster_;
  ViewRenderOptions options_;
  Eigen::Vector3f sun_;
  std::vector<Eigen::Vector3f> face_normals_;  // the mesh's, made once: shading needs one a pixel
  // Per face, uv per metre of its plane (duv = J dp for a step dp in it): a pixel's footprint.
  std::vector<Eigen::Matrix<float, 2, 3>> uv_jacobians_;
  std::shared_ptr<DirectionCache> directions_;
};

}  // namespace scanmerge::sim
