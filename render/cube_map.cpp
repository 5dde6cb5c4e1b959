#include "render/cube_map.h"

#include <stdexcept>

#include <Eigen/Geometry>

#include "geom/rigid3.h"

namespace scanmerge::render {

namespace {

// The table of cube_map.h, once: per face, the scan-frame axes of image right, image down and the
// viewing direction.
struct FaceAxes {
  std::string_view name;
  Eigen::Vector3d right;
  Eigen::Vector3d down;
  Eigen::Vector3d forward;
};

const FaceAxes& Axes(CubeFace face) {
  static const std::array<FaceAxes, kNumCubeFaces> kAxes = {{
      {"px", -Eigen::Vector3d::UnitZ(), Eigen::Vector3d::UnitY(), Eigen::Vector3d::UnitX()},
      {"nx", Eigen::Vector3d::UnitZ(), Eigen::Vector3d::UnitY(), -Eigen::Vector3d::UnitX()},
      {"py", Eigen::Vector3d::UnitX(), -Eigen::Vector3d::UnitZ(), Eigen::Vector3d::UnitY()},
      {"ny", Eigen::Vector3d::UnitX(), Eigen::Vector3d::UnitZ(), -Eigen::Vector3d::UnitY()},
      {"pz", Eigen::Vector3d::UnitX(), Eigen::Vector3d::UnitY(), Eigen::Vector3d::UnitZ()},
      {"nz", -Eigen::Vector3d::UnitX(), Eigen::Vector3d::UnitY(), -Eigen::Vector3d::UnitZ()},
  }};
  const int i = static_cast<int>(face);
  if (i < 0 || i >= kNumCubeFaces) throw std::invalid_argument("CubeFace out of range");
  return kAxes[i];
}

}  // namespace

std::string_view CubeFaceName(CubeFace face) { return Axes(face).name; }

Eigen::Matrix3d CubeFaceRotation(CubeFace face) {
  const FaceAxes& axes = Axes(face);
  Eigen::Matrix3d cam_from_scan;
  cam_from_scan.row(0) = axes.right.transpose();
  cam_from_scan.row(1) = axes.down.transpose();
  cam_from_scan.row(2) = axes.forward.transpose();
  return cam_from_scan;
}

geom::Camera CubeFaceCamera(int size) {
  if (size < 1) throw std::invalid_argument("CubeFaceCamera: size must be >= 1");
  const double half = 0.5 * size;
  return geom::Camera::Pinhole(0, size, size, half, half, half, half);
}

std::vector<SplatView> CubeMapViews(int size, const Eigen::Vector3d& centre_in_scan) {
  const geom::Camera camera = CubeFaceCamera(size);
  std::vector<SplatView> views;
  views.reserve(kNumCubeFaces);
  for (CubeFace face : kCubeFaces) {
    const Eigen::Matrix3d rotation = CubeFaceRotation(face);
    views.push_back(
        {camera, geom::Rigid3(Eigen::Quaterniond(rotation), -rotation * centre_in_scan)});
  }
  return views;
}

}  // namespace scanmerge::render
