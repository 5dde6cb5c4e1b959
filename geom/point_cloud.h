// Compact point storage: float xyz and packed 8-bit colour, so 100M points fit in a few GB.
// Optional attributes are either empty or exactly as long as `xyz`.
#pragma once

#include <array>
#include <cstdint>
#include <vector>

#include <Eigen/Core>

namespace scanmerge::geom {

using Rgb8 = std::array<uint8_t, 3>;

struct PointCloud {
  std::vector<Eigen::Vector3f> xyz;
  std::vector<Rgb8> rgb;                 // empty or size()
  std::vector<Eigen::Vector3f> normals;  // empty or size()
  std::vector<float> intensity;          // empty or size()

  size_t size() const { return xyz.size(); }
  bool empty() const { return xyz.empty(); }
  bool HasColors() const { return !rgb.empty(); }
  bool HasNormals() const { return !normals.empty(); }
  bool HasIntensity() const { return !intensity.empty(); }

  void Reserve(size_t n, bool colors, bool normals_too, bool intensities);
  // True when every optional attribute is empty or sized like xyz.
  bool IsConsistent() const;
  // Axis-aligned bounds; both are zero for an empty cloud.
  void Bounds(Eigen::Vector3f* min, Eigen::Vector3f* max) const;
  size_t BytesPerPoint() const;
};

}  // namespace scanmerge::geom
