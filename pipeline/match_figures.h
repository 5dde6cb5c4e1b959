// Render-and-compare images, for a person to judge matching and registration at a glance: a
// synthetic view beside the captured image it was matched with, the matches drawn as lines (as
// the paper's figures of synthetic-to-ground and synthetic-to-aerial matches), and the laser points
// projected into a captured image by a registration, coloured by range and blended over it.
#pragma once

#include <cstdint>
#include <span>

#include <Eigen/Core>

#include "geom/camera.h"
#include "geom/point_cloud.h"
#include "geom/rigid3.h"
#include "render/image.h"

namespace scanmerge::pipeline {

// `synthetic` on the left, `captured` on the right, both scaled to the taller one's height; a line
// and two circles per match (xy in each image's own pixels, COLMAP convention). Colours cycle so
// that crossing lines can be told apart. Throws std::invalid_argument for an empty image or spans
// of different lengths.
render::Image<geom::Rgb8> DrawMatches(const render::Image<geom::Rgb8>& synthetic,
                                      const render::Image<geom::Rgb8>& captured,
                                      std::span<const Eigen::Vector2d> xy_synthetic,
                                      std::span<const Eigen::Vector2d> xy_captured);

struct OverlaySummary {
  int64_t projected = 0;  // points in front of the camera and inside the image
  int64_t visible = 0;    // pixels a point won (the nearest point per pixel is drawn)
};

// The scan's points through cam_from_scan = cam_from_sfm * sfm_from_scan into `camera`, nearest per
// pixel, coloured by their distance from the camera (near red to far blue, over the 2nd to 98th
// percentile) and blended with `opacity` in [0, 1] over `captured`, which must be camera-sized.
// Throws std::invalid_argument for a size mismatch or an opacity outside [0, 1].
render::Image<geom::Rgb8> OverlayScan(const render::Image<geom::Rgb8>& captured,
                                      const geom::Camera& camera, const geom::Rigid3& cam_from_sfm,
                                      const geom::Sim3& sfm_from_scan,
                                      const geom::PointCloud& points_in_scan, double opacity,
                                      OverlaySummary* summary = nullptr);

}  // namespace scanmerge::pipeline
