#include "pipeline/surface_visibility.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace scanmerge::pipeline {

SurfacePieces::SurfacePieces(const geom::Mesh& mesh, double spacing) {
  if (!(spacing > 0) || !std::isfinite(spacing))
    throw std::invalid_argument("SurfacePieces: spacing must be finite and > 0");
  const std::vector<double> areas = mesh.FaceAreas();
  first_.reserve(mesh.NumFaces());
  k_.reserve(mesh.NumFaces());
  for (size_t f = 0; f < mesh.NumFaces(); ++f) {
    const Eigen::Vector3f a = mesh.vertices[mesh.triangles[f][0]];
    const Eigen::Vector3f b = mesh.vertices[mesh.triangles[f][1]];
    const Eigen::Vector3f c = mesh.vertices[mesh.triangles[f][2]];
    const int k = std::max(1, int(std::ceil(std::sqrt(areas[f]) / spacing)));
    first_.push_back(uint32_t(centroid_.size()));
    k_.push_back(k);
    const double share = areas[f] / (double(k) * k);
    // Row i of the grid holds, for each j, the upright triangle with its centroid at
    // (i + 1/3, j + 1/3) steps and, but for the last j, the inverted one at (i + 2/3, j + 2/3):
    // PieceAt's numbering.
    for (int i = 0; i < k; ++i) {
      for (int j = 0; i + j < k; ++j) {
        for (const float offset : {1.0f / 3.0f, 2.0f / 3.0f}) {
          if (offset > 0.5f && i + j + 1 >= k) continue;
          const float u = (float(i) + offset) / float(k), v = (float(j) + offset) / float(k);
          centroid_.push_back(a + u * (b - a) + v * (c - a));
          face_.push_back(uint32_t(f));
          area_.push_back(share);
        }
      }
    }
  }
}

size_t SurfacePieces::PieceAt(uint32_t face, const Eigen::Vector2f& uv) const {
  const int k = k_[face];
  const float u = std::clamp(uv.x(), 0.0f, 1.0f) * float(k);
  const float v = std::clamp(uv.y(), 0.0f, 1.0f) * float(k);
  const int i = std::min(k - 1, int(u));
  const int j = std::min(k - 1 - i, int(v));
  const bool inverted = (u - float(i)) + (v - float(j)) > 1.0f && i + j + 1 < k;
  // Rows before i hold 2 (k - r) - 1 pieces each: 2 i k - i^2 in all.
  return first_[face] + size_t(2 * i * k - i * i + 2 * j + (inverted ? 1 : 0));
}

double SurfaceMask::KeptArea() const {
  double area = 0.0;
  for (size_t k = 0; k < kept.size(); ++k) {
    if (kept[k]) area += pieces->area(k);
  }
  return area;
}

void ScannerReach::Check() const {
  if (!(std::isfinite(min_range) && std::isfinite(max_range) && min_range >= 0 &&
        min_range < max_range)) {
    throw std::invalid_argument("ScannerReach: 0 <= min_range < max_range expected");
  }
  if (!(min_elevation_deg >= -90 && min_elevation_deg <= max_elevation_deg &&
        max_elevation_deg <= 90)) {
    throw std::invalid_argument("ScannerReach: -90 <= min_elevation <= max_elevation <= 90");
  }
}

nlohmann::json ScannerReach::ToJson() const {
  return {{"min_range", min_range},
          {"max_range", max_range},
          {"min_elevation_deg", min_elevation_deg},
          {"max_elevation_deg", max_elevation_deg}};
}

std::vector<int32_t> SeenPieces(const render::RayCaster& caster, const SurfacePieces& pieces,
                                const Eigen::Vector3f& origin, const ScannerReach& reach) {
  reach.Check();
  const double sin_min = std::sin(reach.min_elevation_deg * M_PI / 180.0);
  const double sin_max = std::sin(reach.max_elevation_deg * M_PI / 180.0);
  std::vector<render::Ray> rays(pieces.size());
  for (size_t k = 0; k < rays.size(); ++k) {
    rays[k].origin = origin;
    rays[k].direction = pieces.centroid(k) - origin;  // t = 1 at the centroid
    rays[k].t_near = 0.0f;
    rays[k].t_far = 1.0f + 1e-4f;
  }
  std::vector<render::Hit> hits(rays.size());
  caster.Intersect(rays, hits);
  std::vector<int32_t> seen;
  for (size_t k = 0; k < rays.size(); ++k) {
    const double range = rays[k].direction.norm();
    if (range < reach.min_range || range > reach.max_range || !hits[k].valid()) continue;
    const double sin_elevation = rays[k].direction.z() / range;
    if (sin_elevation < sin_min - 1e-9 || sin_elevation > sin_max + 1e-9) continue;
    // Its own face, or another one touching the centroid (a shared edge, rounding).
    if (hits[k].prim_id == pieces.face(k) || hits[k].t > 1.0f - 1e-4f) seen.push_back(int32_t(k));
  }
  return seen;
}

}  // namespace scanmerge::pipeline
