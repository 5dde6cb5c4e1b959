// An SfM model as COLMAP stores it: cameras, images with their 2D points, and 3D points with
// tracks. Each table keeps the order it was read in (so a binary round trip is byte-identical) and
// an index by id.
#pragma once

#include <cstdint>
#include <limits>
#include <string>
#include <unordered_map>
#include <vector>

#include <Eigen/Core>

#include "geom/camera.h"
#include "geom/point_cloud.h"
#include "geom/rigid3.h"

namespace scanmerge::geom {

// COLMAP's kInvalidPoint3DId; written as -1 in text files.
inline constexpr uint64_t kInvalidPoint3DId = std::numeric_limits<uint64_t>::max();

struct Point2D {
  Eigen::Vector2d xy = Eigen::Vector2d::Zero();
  uint64_t point3D_id = kInvalidPoint3DId;
  bool HasPoint3D() const { return point3D_id != kInvalidPoint3DId; }
};

struct Image {
  uint32_t image_id = 0;
  uint32_t camera_id = 0;
  std::string name;
  Rigid3 cam_from_world;
  std::vector<Point2D> points2D;
};

struct TrackElement {
  uint32_t image_id = 0;
  uint32_t point2D_idx = 0;
};

struct Point3D {
  uint64_t point3D_id = 0;
  Eigen::Vector3d xyz = Eigen::Vector3d::Zero();
  Rgb8 rgb = {0, 0, 0};
  double error = -1.0;  // mean reprojection error in pixels; -1 when unknown
  std::vector<TrackElement> track;
};

// A table in file order with a lookup by id.
template <typename Id, typename T>
class IdTable {
 public:
  // Returns false (and changes nothing) when the id exists already.
  bool Add(Id id, T value) {
    if (index_.count(id) != 0) return false;
    index_.emplace(id, items_.size());
    items_.push_back(std::move(value));
    return true;
  }
  bool Contains(Id id) const { return index_.count(id) != 0; }
  const T* Find(Id id) const {
    auto it = index_.find(id);
    return it == index_.end() ? nullptr : &items_[it->second];
  }
  T* Find(Id id) {
    auto it = index_.find(id);
    return it == index_.end() ? nullptr : &items_[it->second];
  }
  size_t size() const { return items_.size(); }
  bool empty() const { return items_.empty(); }
  auto begin() { return items_.begin(); }
  auto end() { return items_.end(); }
  auto begin() const { return items_.begin(); }
  auto end() const { return items_.end(); }
  void clear() {
    items_.clear();
    index_.clear();
  }

 private:
  std::vector<T> items_;
  std::unordered_map<Id, size_t> index_;
};

struct Reconstruction {
  IdTable<uint32_t, Camera> cameras;
  IdTable<uint32_t, Image> images;
  IdTable<uint64_t, Point3D> points3D;

  // Every reference resolves: image cameras, 2D-3D links both ways, track elements. On failure,
  // `why` says which id is dangling.
  bool IsConsistent(std::string* why) const;
  // Mean reprojection error over all observations, in pixels (0 when there are none).
  double MeanReprojectionError() const;
  size_t NumObservations() const;
};

}  // namespace scanmerge::geom
