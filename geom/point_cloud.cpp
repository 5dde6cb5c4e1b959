#include "geom/point_cloud.h"

namespace scanmerge::geom {

void PointCloud::Reserve(size_t n, bool colors, bool normals_too, bool intensities) {
  xyz.reserve(n);
  if (colors) rgb.reserve(n);
  if (normals_too) normals.reserve(n);
  if (intensities) intensity.reserve(n);
}

bool PointCloud::IsConsistent() const {
  const size_t n = xyz.size();
  return (rgb.empty() || rgb.size() == n) && (normals.empty() || normals.size() == n) &&
         (intensity.empty() || intensity.size() == n);
}

void PointCloud::Bounds(Eigen::Vector3f* min, Eigen::Vector3f* max) const {
  if (xyz.empty()) {
    min->setZero();
    max->setZero();
    return;
  }
  *min = xyz.front();
  *max = xyz.front();
  for (const Eigen::Vector3f& p : xyz) {
    *min = min->cwiseMin(p);
    *max = max->cwiseMax(p);
  }
}

size_t PointCloud::BytesPerPoint() const {
  return sizeof(Eigen::Vector3f) + (HasColors() ? sizeof(Rgb8) : 0) +
         (HasNormals() ? sizeof(Eigen::Vector3f) : 0) + (HasIntensity() ? sizeof(float) : 0);
}

}  // namespace scanmerge::geom
