// The capture rigs of the paper's Table I. Ground: stations on a grid over the walkable ground, 45
// images each (pitch -40..40 step 20, yaw 0..320 step 40; 35 mm lens on a 36 x 24 mm sensor).
// Aerial: one nadir and four 45-degree oblique flight paths (24 mm lens on a 23.5 x 15.6 mm
// sensor).
#pragma once

#include <string>
#include <vector>

#include <Eigen/Core>

#include "geom/camera.h"
#include "geom/rigid3.h"

namespace scanmerge::sim {

struct GroundRigOptions {
  double grid_spacing = 3.0;   // m, the paper's grid
  double camera_height = 1.5;  // m above the floor (tripod head)
  int width = 1152;            // 5760 x 3840 scaled; 3:2
  int height = 768;
  double focal_mm = 35.0;
  double sensor_width_mm = 36.0;
  double min_pitch_deg = -40.0, max_pitch_deg = 40.0, pitch_step_deg = 20.0;
  double min_yaw_deg = 0.0, max_yaw_deg = 320.0, yaw_step_deg = 40.0;
  void Check() const;
};

struct AerialRigOptions {
  double altitude = 40.0;        // m above the ground
  double oblique_deg = 45.0;     // tilt of the four oblique paths from nadir
  double forward_overlap = 0.8;  // along a flight line
  double side_overlap = 0.7;     // between flight lines
  int width = 982;               // 4912 x 3264 scaled
  int height = 653;
  double focal_mm = 24.0;
  double sensor_width_mm = 23.5;
  void Check() const;
};

// A point on the walkable ground where a station may stand.
struct GroundStation {
  int id = 0;
  Eigen::Vector3d floor_point;  // on the floor; the camera stands camera_height above it
  bool indoor = false;
  int region = -1;  // index of the walkable region it lies in
};

struct CapturedView {
  std::string name;  // file name under images/
  geom::Camera camera;
  geom::Rigid3 cam_from_world;
  int station = -1;  // ground station id, -1 for aerial images
  bool aerial = false;
  bool indoor = false;
  int flight_path = -1;  // 0 nadir, 1..4 oblique; -1 for ground images
};

// Intrinsics from a lens and a sensor: f = focal_mm / sensor_width_mm * width, principal point at
// the image centre, no distortion.
geom::Camera CameraFromLens(uint32_t camera_id, int width, int height, double focal_mm,
                            double sensor_width_mm);

// cam_from_world for a camera at `centre` looking along yaw (about +Z, from +X towards +Y) and
// pitch (up positive), with no roll: image x to the right of the view, image y towards the ground.
geom::Rigid3 LookFromYawPitch(const Eigen::Vector3d& centre, double yaw, double pitch);

// The 45 views of a ground station, named "g<station>_p<pitch idx>_y<yaw idx>.png".
std::vector<CapturedView> GroundStationViews(const GroundStation& station,
                                             const geom::Camera& camera,
                                             const GroundRigOptions& options);

// Five flight paths over the box [min, max] (xy of the site; z = ground height): a nadir lawnmower
// grid and four oblique grids looking north, south, east and west at the site, spaced for the
// requested overlaps.
std::vector<CapturedView> AerialViews(const Eigen::Vector2d& site_min,
                                      const Eigen::Vector2d& site_max, double ground_z,
                                      const geom::Camera& camera, const AerialRigOptions& options);

}  // namespace scanmerge::sim
