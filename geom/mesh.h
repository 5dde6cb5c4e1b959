// Triangle mesh with optional per-vertex colours, normals and UVs, and per-face material ids.
#pragma once

#include <array>
#include <cstdint>
#include <vector>

#include <Eigen/Core>

#include "geom/point_cloud.h"

namespace scanmerge::geom {

struct Mesh {
  std::vector<Eigen::Vector3f> vertices;
  std::vector<Eigen::Vector3i> triangles;  // vertex indices, counter-clockwise seen from outside
  std::vector<Rgb8> colors;                // per vertex, empty or vertices.size()
  std::vector<Eigen::Vector3f> normals;    // per vertex, empty or vertices.size()
  std::vector<Eigen::Vector2f> uvs;        // per vertex, empty or vertices.size()
  std::vector<int32_t> material_ids;       // per face, empty or triangles.size()

  size_t NumVertices() const { return vertices.size(); }
  size_t NumFaces() const { return triangles.size(); }

  double FaceArea(size_t f) const;
  Eigen::Vector3d FaceCenter(size_t f) const;
  // Unit normal by the right-hand rule; zero for a degenerate face.
  Eigen::Vector3d FaceNormal(size_t f) const;
  std::vector<double> FaceAreas() const;
  std::vector<Eigen::Vector3f> FaceCenters() const;
  double SurfaceArea() const;
  // For each face, the faces sharing an edge with it (sorted, without itself).
  std::vector<std::vector<int32_t>> FaceAdjacency() const;

  // True when attributes are sized consistently and every index is in range.
  bool IsConsistent() const;
  // Appends `other`, offsetting its indices; attributes present in only one side are dropped.
  void Append(const Mesh& other);
};

}  // namespace scanmerge::geom
