#include "render/camera_rays.h"

#include <cmath>
#include <limits>
#include <numbers>
#include <stdexcept>
#include <string>

#include <Eigen/Geometry>

namespace scanmerge::render {

Image<Eigen::Vector3f> CameraRayDirections(const geom::Camera& camera) {
  if (!camera.IsValid()) {
    throw std::invalid_argument("CameraRayDirections: camera " + std::to_string(camera.camera_id) +
                                " has bad parameters for its model");
  }
  constexpr uint64_t kMaxSide = std::numeric_limits<int>::max();
  if (camera.width > kMaxSide || camera.height > kMaxSide ||
      camera.width * camera.height > kMaxSide) {
    throw std::invalid_argument("CameraRayDirections: camera " + std::to_string(camera.camera_id) +
                                " is too large to cast");
  }
  const int width = static_cast<int>(camera.width);
  const int height = static_cast<int>(camera.height);
  Image<Eigen::Vector3f> directions(width, height, Eigen::Vector3f::Zero());
  if (!camera.HasDistortion()) {
    const double fx = camera.FocalX(), fy = camera.FocalY();
    const double cx = camera.PrincipalX(), cy = camera.PrincipalY();
    for (int y = 0; y < height; ++y) {
      const double v = (y + 0.5 - cy) / fy;
      for (int x = 0; x < width; ++x) {
        directions(x, y) = Eigen::Vector3d((x + 0.5 - cx) / fx, v, 1.0).normalized().cast<float>();
      }
    }
    return directions;
  }
  for (int y = 0; y < height; ++y) {
    for (int x = 0; x < width; ++x) {
      directions(x, y) = camera.RayFromImg(Eigen::Vector2d(x + 0.5, y + 0.5)).cast<float>();
    }
  }
  return directions;
}

std::vector<Ray> CameraRays(const Image<Eigen::Vector3f>& directions_in_cam,
                            const geom::Rigid3& cam_from_world) {
  const Eigen::Matrix3f world_from_cam =
      cam_from_world.rotation.toRotationMatrix().transpose().cast<float>();
  const Eigen::Vector3f centre = cam_from_world.Origin().cast<float>();
  std::vector<Ray> rays(directions_in_cam.pixels.size());
  for (size_t i = 0; i < rays.size(); ++i) {
    rays[i].origin = centre;
    rays[i].direction = world_from_cam * directions_in_cam.pixels[i];
  }
  return rays;
}

namespace {

// Camera rays go to the caster in 4 x 4 pixel tiles, one 16-ray packet each: square packets stay
// together through the BVH longer than 16 x 1 rows (about 1.4 times the rays per second here). Ray
// i is pixel (within % 4, within / 4) of tile i / 16, tiles row-major; partial tiles at the right
// and bottom edges are padded with invalid rays, which Embree skips.
constexpr int kTile = 4;

struct TileOrder {
  explicit TileOrder(const Image<Eigen::Vector3f>& image)
      : width(image.width),
        height(image.height),
        tiles_x((image.width + kTile - 1) / kTile),
        tiles_y((image.height + kTile - 1) / kTile) {}

  size_t NumRays() const { return static_cast<size_t>(tiles_x) * tiles_y * kTile * kTile; }

  // The row-major index of ray i's pixel, or -1 for padding.
  int64_t PixelOf(size_t i) const {
    const size_t tile = i / (kTile * kTile);
    const int within = static_cast<int>(i % (kTile * kTile));
    const int x = static_cast<int>(tile % tiles_x) * kTile + within % kTile;
    const int y = static_cast<int>(tile / tiles_x) * kTile + within / kTile;
    if (x >= width || y >= height) return -1;
    return static_cast<int64_t>(y) * width + x;
  }

  int width, height, tiles_x, tiles_y;
};

// Casts every pixel's ray and calls take(pixel index, hit) for each, from the caster's threads.
template <typename Take>
void CastTiles(const RayCaster& caster, const Image<Eigen::Vector3f>& directions_in_cam,
               const geom::Rigid3& cam_from_world, const Take& take) {
  const Eigen::Matrix3f world_from_cam =
      cam_from_world.rotation.toRotationMatrix().transpose().cast<float>();
  const Eigen::Vector3f centre = cam_from_world.Origin().cast<float>();
  const TileOrder order(directions_in_cam);
  caster.IntersectStream(
      order.NumRays(),
      [&](size_t first, std::span<Ray> rays) {
        for (size_t i = 0; i < rays.size(); ++i) {
          const int64_t pixel = order.PixelOf(first + i);
          if (pixel < 0) {
            rays[i].t_far = -1.0f;  // an empty segment: invalid, so skipped
            continue;
          }
          rays[i].origin = centre;
          rays[i].direction = world_from_cam * directions_in_cam.pixels[pixel];
        }
      },
      [&](size_t first, std::span<const Ray>, std::span<const Hit> hits) {
        for (size_t i = 0; i < hits.size(); ++i) {
          const int64_t pixel = order.PixelOf(first + i);
          if (pixel >= 0) take(static_cast<size_t>(pixel), hits[i]);
        }
      },
      RayCoherence::kCoherent);
}

}  // namespace

Image<Hit> CastCameraHits(const RayCaster& caster, const Image<Eigen::Vector3f>& directions_in_cam,
                          const geom::Rigid3& cam_from_world) {
  Image<Hit> hits(directions_in_cam.width, directions_in_cam.height, Hit{});
  CastTiles(caster, directions_in_cam, cam_from_world,
            [&](size_t pixel, const Hit& hit) { hits.pixels[pixel] = hit; });
  return hits;
}

CameraImages CastCamera(const RayCaster& caster, const Image<Eigen::Vector3f>& directions_in_cam,
                        const geom::Rigid3& cam_from_world) {
  const int width = directions_in_cam.width, height = directions_in_cam.height;
  constexpr float kInf = std::numeric_limits<float>::infinity();
  CameraImages images{Image<float>(width, height, kInf), Image<float>(width, height, kInf),
                      Image<int32_t>(width, height, -1), Image<int32_t>(width, height, -1)};
  CastTiles(caster, directions_in_cam, cam_from_world, [&](size_t pixel, const Hit& hit) {
    if (!hit.valid()) return;
    // The direction is unit and the rotation keeps its camera-frame z, so z = t * d_z.
    images.depth.pixels[pixel] = hit.t * directions_in_cam.pixels[pixel].z();
    images.distance.pixels[pixel] = hit.t;
    images.face_id.pixels[pixel] = static_cast<int32_t>(hit.prim_id);
    images.geometry_id.pixels[pixel] = static_cast<int32_t>(hit.geom_id);
  });
  return images;
}

CameraImages CastCamera(const RayCaster& caster, const geom::Camera& camera,
                        const geom::Rigid3& cam_from_world) {
  return CastCamera(caster, CameraRayDirections(camera), cam_from_world);
}

std::vector<Eigen::Vector3f> DesernoSphereDirections(int n) {
  if (n < 1) throw std::invalid_argument("DesernoSphereDirections: n must be >= 1");
  constexpr double kPi = std::numbers::pi;
  // Deserno's algorithm on the unit sphere: a is the area per point, d its side; M_theta rings of
  // spacing d_theta, and on each ring M_phi points of spacing close to d_phi = a / d_theta.
  const double a = 4.0 * kPi / n;
  const double d = std::sqrt(a);
  const long m_theta = std::lround(kPi / d);
  const double d_theta = kPi / m_theta;
  const double d_phi = a / d_theta;
  std::vector<Eigen::Vector3f> directions;
  directions.reserve(n + n / 10 + 4);
  for (long m = 0; m < m_theta; ++m) {
    const double theta = kPi * (m + 0.5) / m_theta;
    const long m_phi = std::lround(2.0 * kPi * std::sin(theta) / d_phi);
    for (long k = 0; k < m_phi; ++k) {
      const double phi = 2.0 * kPi * k / m_phi;
      directions.emplace_back(Eigen::Vector3d(std::sin(theta) * std::cos(phi),
                                              std::sin(theta) * std::sin(phi), std::cos(theta))
                                  .cast<float>());
    }
  }
  return directions;
}

SphereCast CastSphere(const RayCaster& caster, const Eigen::Vector3f& origin, int n,
                      float max_distance) {
  SphereCast cast;
  cast.directions = DesernoSphereDirections(n);
  std::vector<Ray> rays(cast.directions.size());
  for (size_t i = 0; i < rays.size(); ++i) {
    rays[i].origin = origin;
    rays[i].direction = cast.directions[i];
    rays[i].t_far = max_distance;
  }
  cast.hits.resize(rays.size());
  // All rays share the origin, but they fan out over the whole sphere, so a packet of 16 is not
  // coherent.
  caster.Intersect(rays, cast.hits, RayCoherence::kIncoherent);
  return cast;
}

}  // namespace scanmerge::render
