// What terrestrial scanners see of a mesh's surface, piece by piece: each face is cut into the k^2
// triangles of its barycentric k x k grid, k = ceil(sqrt(area) / spacing) (at least 1: the face
// itself), and a piece is seen from a scanner when the segment to its centroid is unoccluded,
// within the scanner's range and elevation limits. Per piece, not per ray of a sampling, so the
// many tiny faces of complex structure count exactly, and a large wall counts as far as it is seen.
// Plan evaluation counts what each station's scan would cover; eval keeps the surface some ground
// station sees as the ground truth of completeness, what the paper's laser-scanning method gives.
#pragma once

#include <cstdint>
#include <span>
#include <vector>

#include <Eigen/Core>
#include <nlohmann/json.hpp>

#include "geom/mesh.h"
#include "render/ray_caster.h"

namespace scanmerge::pipeline {

class SurfacePieces {
 public:
  // spacing > 0 (metres, the mesh's units); throws std::invalid_argument otherwise.
  SurfacePieces(const geom::Mesh& mesh, double spacing);

  size_t size() const { return centroid_.size(); }
  const Eigen::Vector3f& centroid(size_t piece) const { return centroid_[piece]; }
  uint32_t face(size_t piece) const { return face_[piece]; }
  double area(size_t piece) const { return area_[piece]; }

  // The piece holding the point at barycentric (u, v) of `face` (x = (1 - u - v) v0 + u v1 + v v2,
  // as geom::SurfaceSamples gives it); values just outside [0, 1] are clamped.
  size_t PieceAt(uint32_t face, const Eigen::Vector2f& uv) const;

 private:
  std::vector<Eigen::Vector3f> centroid_;
  std::vector<uint32_t> face_;
  std::vector<double> area_;
  std::vector<uint32_t> first_;  // per face: its first piece
  std::vector<int32_t> k_;       // per face: grid subdivisions
};

// A part of the surface: the pieces marked in `kept`.
struct SurfaceMask {
  const SurfacePieces* pieces = nullptr;
  std::vector<uint8_t> kept;  // per piece

  bool Keeps(uint32_t face, const Eigen::Vector2f& uv) const {
    return kept[pieces->PieceAt(face, uv)] != 0;
  }
  double KeptArea() const;
};

// The scanner: sim/laser_scanner.h's defaults (a Leica ScanStation P30).
struct ScannerReach {
  double min_range = 0.4;  // m
  double max_range = 120.0;
  double min_elevation_deg = -55.0;
  double max_elevation_deg = 90.0;
  // Throws std::invalid_argument unless 0 <= min_range < max_range and -90 <= min <= max <= 90
  // (finite).
  void Check() const;
  nlohmann::json ToJson() const;
};

// The pieces a scanner at `origin` (z up) sees, ascending. `caster` holds the mesh alone, as
// geometry 0.
std::vector<int32_t> SeenPieces(const render::RayCaster& caster, const SurfacePieces& pieces,
                                const Eigen::Vector3f& origin, const ScannerReach& reach);

}  // namespace scanmerge::pipeline
