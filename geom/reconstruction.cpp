#include "geom/reconstruction.h"

#include <unordered_set>

namespace scanmerge::geom {

bool Reconstruction::IsConsistent(std::string* why) const {
  auto fail = [&](const std::string& message) {
    if (why != nullptr) *why = message;
    return false;
  };
  for (const Image& image : images) {
    if (!cameras.Contains(image.camera_id)) {
      return fail("image " + std::to_string(image.image_id) + " names camera " +
                  std::to_string(image.camera_id) + ", which does not exist");
    }
    for (const Point2D& p : image.points2D) {
      if (p.HasPoint3D() && !points3D.Contains(p.point3D_id)) {
        return fail("image " + std::to_string(image.image_id) + " names point3D " +
                    std::to_string(p.point3D_id) + ", which does not exist");
      }
    }
  }
  size_t linked_points2D = 0;
  for (const Image& image : images) {
    for (const Point2D& p : image.points2D) linked_points2D += p.HasPoint3D();
  }
  size_t track_elements = 0;
  std::unordered_set<uint64_t> seen;
  for (const Point3D& point : points3D) {
    track_elements += point.track.size();
    for (const TrackElement& el : point.track) {
      if (!seen.insert((uint64_t{el.image_id} << 32) | el.point2D_idx).second) {
        return fail("2D point " + std::to_string(el.point2D_idx) + " of image " +
                    std::to_string(el.image_id) + " is listed twice in tracks");
      }
      const Image* image = images.Find(el.image_id);
      if (image == nullptr) {
        return fail("point3D " + std::to_string(point.point3D_id) + " names image " +
                    std::to_string(el.image_id) + ", which does not exist");
      }
      if (el.point2D_idx >= image->points2D.size()) {
        return fail("point3D " + std::to_string(point.point3D_id) + " names 2D point " +
                    std::to_string(el.point2D_idx) + " of image " + std::to_string(el.image_id) +
                    ", which has " + std::to_string(image->points2D.size()));
      }
      if (image->points2D[el.point2D_idx].point3D_id != point.point3D_id) {
        return fail("point3D " + std::to_string(point.point3D_id) + " and 2D point " +
                    std::to_string(el.point2D_idx) + " of image " + std::to_string(el.image_id) +
                    " do not name each other");
      }
    }
  }
  // Track elements are distinct and each names a 2D point that names it back, so equal counts mean
  // the links are a bijection: no 2D point is missing from its point's track.
  if (linked_points2D != track_elements) {
    return fail(std::to_string(linked_points2D) + " 2D points name a point3D but tracks hold " +
                std::to_string(track_elements) + " elements");
  }
  return true;
}

double Reconstruction::MeanReprojectionError() const {
  double sum = 0.0;
  size_t count = 0;
  for (const Image& image : images) {
    const Camera* camera = cameras.Find(image.camera_id);
    if (camera == nullptr) continue;
    for (const Point2D& p : image.points2D) {
      const Point3D* point = p.HasPoint3D() ? points3D.Find(p.point3D_id) : nullptr;
      if (point == nullptr) continue;
      const Eigen::Vector3d in_cam = image.cam_from_world * point->xyz;
      if (in_cam.z() <= 0.0) continue;
      sum += (camera->ImgFromCam(in_cam) - p.xy).norm();
      ++count;
    }
  }
  return count == 0 ? 0.0 : sum / static_cast<double>(count);
}

size_t Reconstruction::NumObservations() const {
  size_t n = 0;
  for (const Point3D& point : points3D) n += point.track.size();
  return n;
}

}  // namespace scanmerge::geom
