// Rays of whole images and of ray bundles around a point, cast with RayCaster: the depth, distance
// and face-id images of a COLMAP camera at a pose, and the evenly spread bundle the scan planner
// casts.
#pragma once

#include <cstdint>
#include <limits>
#include <span>
#include <vector>

#include <Eigen/Core>

#include "geom/camera.h"
#include "geom/rigid3.h"
#include "render/image.h"
#include "render/ray_caster.h"

namespace scanmerge::render {

// The unit viewing direction of every pixel centre ((x + 0.5, y + 0.5)) in the camera frame.
// Pinhole models in closed form; distorted ones through geom::Camera::RayFromImg, which inverts the
// distortion by iteration and is slow, so compute this once per camera and reuse it for every pose.
// Throws std::invalid_argument for a camera that is not IsValid().
Image<Eigen::Vector3f> CameraRayDirections(const geom::Camera& camera);

// The world-frame rays of a camera at cam_from_world, row-major, from CameraRayDirections: origin
// the camera centre, unit directions, so t is the distance from the centre.
std::vector<Ray> CameraRays(const Image<Eigen::Vector3f>& directions_in_cam,
                            const geom::Rigid3& cam_from_world);

// The nearest hit of every pixel, for renderers that shade from the face, barycentrics and normal.
// The rays are made on the fly and cast as coherent 4 x 4 pixel packets; no image of rays is held.
Image<Hit> CastCameraHits(const RayCaster& caster, const Image<Eigen::Vector3f>& directions_in_cam,
                          const geom::Rigid3& cam_from_world);

struct CameraImages {
  Image<float> depth;     // z of the hit in the camera frame (along the optical axis); +inf: no hit
  Image<float> distance;  // from the camera centre to the hit; +inf: no hit
  Image<int32_t> face_id;      // the hit face of its mesh; -1: no hit
  Image<int32_t> geometry_id;  // the hit mesh's geometry id; -1: no hit
};

CameraImages CastCamera(const RayCaster& caster, const Image<Eigen::Vector3f>& directions_in_cam,
                        const geom::Rigid3& cam_from_world);
CameraImages CastCamera(const RayCaster& caster, const geom::Camera& camera,
                        const geom::Rigid3& cam_from_world);

// About n unit directions spread evenly over the sphere by Deserno's "regular placement" (M.
// Deserno, "How to generate equidistributed points on the surface of a sphere", 2004): rings at
// polar angles pi (m + 1/2) / M_theta, each with points spaced as the rings are, so that every
// point owns a patch of area about 4 pi / n. The count is Deserno's N_count, near but not exactly
// n: 998 for n = 1000, 11 for n = 10, 99 988 for n = 100 000. Ordered ring by ring from +z, each
// ring from +x towards +y. Throws std::invalid_argument for n < 1.
std::vector<Eigen::Vector3f> DesernoSphereDirections(int n);

struct SphereCast {
  std::vector<Eigen::Vector3f> directions;  // DesernoSphereDirections(n)
  std::vector<Hit> hits;  // hits[i] of the ray along directions[i]; t is a distance
};

// Casts DesernoSphereDirections(n) from `origin` up to max_distance.
SphereCast CastSphere(const RayCaster& caster, const Eigen::Vector3f& origin, int n,
                      float max_distance = std::numeric_limits<float>::infinity());

}  // namespace scanmerge::render
