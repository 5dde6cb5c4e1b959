#include "sim/rigs.h"

#include <cmath>
#include <cstdio>
#include <stdexcept>

#include <Eigen/Geometry>

namespace scanmerge::sim {
namespace {

constexpr double kDeg = M_PI / 180.0;

int StepCount(double min, double max, double step) {
  return static_cast<int>(std::floor((max - min) / step + 1e-9)) + 1;
}

// Positions 0..n-1 spread over [lo, hi] with at most `spacing` between them, centred.
std::vector<double> Spread(double lo, double hi, double spacing) {
  const int n = std::max(1, static_cast<int>(std::ceil((hi - lo) / spacing)) + 1);
  const double step = n == 1 ? 0.0 : (hi - lo) / (n - 1);
  std::vector<double> values(n);
  for (int i = 0; i < n; ++i) values[i] = n == 1 ? 0.5 * (lo + hi) : lo + i * step;
  return values;
}

}  // namespace

void GroundRigOptions::Check() const {
  if (!(grid_spacing > 0) || !(camera_height > 0) || width <= 0 || height <= 0 || !(focal_mm > 0) ||
      !(sensor_width_mm > 0) || !(pitch_step_deg > 0) || !(yaw_step_deg > 0) ||
      max_pitch_deg < min_pitch_deg || max_yaw_deg < min_yaw_deg || std::abs(min_pitch_deg) >= 90 ||
      std::abs(max_pitch_deg) >= 90) {
    throw std::invalid_argument("GroundRigOptions: out of range");
  }
}

void AerialRigOptions::Check() const {
  if (!(altitude > 0) || !(oblique_deg >= 0 && oblique_deg < 80) ||
      !(forward_overlap >= 0 && forward_overlap < 1) || !(side_overlap >= 0 && side_overlap < 1) ||
      width <= 0 || height <= 0 || !(focal_mm > 0) || !(sensor_width_mm > 0)) {
    throw std::invalid_argument("AerialRigOptions: out of range");
  }
}

geom::Camera CameraFromLens(uint32_t camera_id, int width, int height, double focal_mm,
                            double sensor_width_mm) {
  const double f = focal_mm / sensor_width_mm * width;
  return geom::Camera::Pinhole(camera_id, width, height, f, f, 0.5 * width, 0.5 * height);
}

geom::Rigid3 LookFromYawPitch(const Eigen::Vector3d& centre, double yaw, double pitch) {
  const Eigen::Vector3d forward(std::cos(pitch) * std::cos(yaw), std::cos(pitch) * std::sin(yaw),
                                std::sin(pitch));
  const Eigen::Vector3d right = Eigen::Vector3d(std::sin(yaw), -std::cos(yaw), 0.0);
  return geom::CamFromAxes(centre, right, forward.cross(right), forward);
}

std::vector<CapturedView> GroundStationViews(const GroundStation& station,
                                             const geom::Camera& camera,
                                             const GroundRigOptions& options) {
  options.Check();
  const Eigen::Vector3d centre = station.floor_point + Eigen::Vector3d(0, 0, options.camera_height);
  const int pitches =
      StepCount(options.min_pitch_deg, options.max_pitch_deg, options.pitch_step_deg);
  const int yaws = StepCount(options.min_yaw_deg, options.max_yaw_deg, options.yaw_step_deg);
  std::vector<CapturedView> views;
  views.reserve(pitches * yaws);
  for (int p = 0; p < pitches; ++p) {
    for (int y = 0; y < yaws; ++y) {
      CapturedView view;
      char name[64];
      std::snprintf(name, sizeof(name), "g%04d_p%d_y%d.png", station.id, p, y);
      view.name = name;
      view.camera = camera;
      view.cam_from_world =
          LookFromYawPitch(centre, (options.min_yaw_deg + y * options.yaw_step_deg) * kDeg,
                           (options.min_pitch_deg + p * options.pitch_step_deg) * kDeg);
      view.station = station.id;
      view.indoor = station.indoor;
      views.push_back(std::move(view));
    }
  }
  return views;
}

std::vector<CapturedView> AerialViews(const Eigen::Vector2d& site_min,
                                      const Eigen::Vector2d& site_max, double ground_z,
                                      const geom::Camera& camera, const AerialRigOptions& options) {
  options.Check();
  const double h = options.altitude;
  // Nadir footprint: across track the image width, along track (north, +Y) the image height.
  const double across = h * camera.width / camera.FocalX();
  const double along = h * camera.height / camera.FocalY();
  const double tilt = options.oblique_deg * kDeg;
  // Footprints of tilted views are stretched by the slant range; space them accordingly.
  const double slant = 1.0 / std::cos(tilt);

  std::vector<CapturedView> views;
  auto add_path = [&](int path, const Eigen::Vector2d& look_dir, double stretch) {
    const Eigen::Vector2d offset = -h * std::tan(path == 0 ? 0.0 : tilt) * look_dir;
    const auto xs =
        Spread(site_min.x(), site_max.x(), (1 - options.side_overlap) * across * stretch);
    const auto ys =
        Spread(site_min.y(), site_max.y(), (1 - options.forward_overlap) * along * stretch);
    int index = 0;
    for (size_t i = 0; i < xs.size(); ++i) {
      for (size_t k = 0; k < ys.size(); ++k) {
        // Serpentine order, as a drone flies a lawnmower pattern.
        const double y = (i % 2 == 0) ? ys[k] : ys[ys.size() - 1 - k];
        const Eigen::Vector2d footprint(xs[i], y);
        const Eigen::Vector2d position = footprint + offset;
        CapturedView view;
        char name[64];
        std::snprintf(name, sizeof(name), "a%d_%04d.png", path, index++);
        view.name = name;
        view.camera = camera;
        const Eigen::Vector3d centre(position.x(), position.y(), ground_z + h);
        view.cam_from_world =
            geom::LookAt(centre, Eigen::Vector3d(footprint.x(), footprint.y(), ground_z));
        view.aerial = true;
        view.flight_path = path;
        views.push_back(std::move(view));
      }
    }
  };
  add_path(0, Eigen::Vector2d::Zero(), 1.0);
  const Eigen::Vector2d directions[4] = {{0, 1}, {0, -1}, {1, 0}, {-1, 0}};
  for (int d = 0; d < 4; ++d) add_path(1 + d, directions[d], slant);
  return views;
}

}  // namespace scanmerge::sim
