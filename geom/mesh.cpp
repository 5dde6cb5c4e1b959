#include "geom/mesh.h"

#include <algorithm>
#include <unordered_map>

#include <Eigen/Geometry>

namespace scanmerge::geom {

double Mesh::FaceArea(size_t f) const {
  const Eigen::Vector3i& t = triangles[f];
  const Eigen::Vector3d a = vertices[t[0]].cast<double>();
  const Eigen::Vector3d b = vertices[t[1]].cast<double>();
  const Eigen::Vector3d c = vertices[t[2]].cast<double>();
  return 0.5 * (b - a).cross(c - a).norm();
}

Eigen::Vector3d Mesh::FaceCenter(size_t f) const {
  const Eigen::Vector3i& t = triangles[f];
  return (vertices[t[0]].cast<double>() + vertices[t[1]].cast<double>() +
          vertices[t[2]].cast<double>()) /
         3.0;
}

Eigen::Vector3d Mesh::FaceNormal(size_t f) const {
  const Eigen::Vector3i& t = triangles[f];
  const Eigen::Vector3d a = vertices[t[0]].cast<double>();
  const Eigen::Vector3d n =
      (vertices[t[1]].cast<double>() - a).cross(vertices[t[2]].cast<double>() - a);
  const double len = n.norm();
  return len > 0.0 ? Eigen::Vector3d(n / len) : Eigen::Vector3d::Zero();
}

std::vector<double> Mesh::FaceAreas() const {
  std::vector<double> areas(triangles.size());
  for (size_t f = 0; f < triangles.size(); ++f) areas[f] = FaceArea(f);
  return areas;
}

std::vector<Eigen::Vector3f> Mesh::FaceCenters() const {
  std::vector<Eigen::Vector3f> centers(triangles.size());
  for (size_t f = 0; f < triangles.size(); ++f) centers[f] = FaceCenter(f).cast<float>();
  return centers;
}

double Mesh::SurfaceArea() const {
  double area = 0.0;
  for (size_t f = 0; f < triangles.size(); ++f) area += FaceArea(f);
  return area;
}

std::vector<std::vector<int32_t>> Mesh::FaceAdjacency() const {
  // Key an undirected edge by its sorted vertex pair.
  std::unordered_map<uint64_t, std::vector<int32_t>> faces_of_edge;
  faces_of_edge.reserve(triangles.size() * 3 / 2 + 1);
  for (size_t f = 0; f < triangles.size(); ++f) {
    for (int k = 0; k < 3; ++k) {
      uint32_t a = triangles[f][k], b = triangles[f][(k + 1) % 3];
      if (a > b) std::swap(a, b);
      faces_of_edge[(uint64_t{a} << 32) | b].push_back(static_cast<int32_t>(f));
    }
  }
  std::vector<std::vector<int32_t>> adjacency(triangles.size());
  for (const auto& [edge, faces] : faces_of_edge) {
    for (int32_t f : faces) {
      for (int32_t g : faces) {
        if (f != g) adjacency[f].push_back(g);
      }
    }
  }
  for (auto& list : adjacency) {
    std::sort(list.begin(), list.end());
    list.erase(std::unique(list.begin(), list.end()), list.end());
  }
  return adjacency;
}

bool Mesh::IsConsistent() const {
  const size_t nv = vertices.size();
  if ((!colors.empty() && colors.size() != nv) || (!normals.empty() && normals.size() != nv) ||
      (!uvs.empty() && uvs.size() != nv) ||
      (!material_ids.empty() && material_ids.size() != triangles.size())) {
    return false;
  }
  for (const Eigen::Vector3i& t : triangles) {
    for (int k = 0; k < 3; ++k) {
      if (t[k] < 0 || static_cast<size_t>(t[k]) >= nv) return false;
    }
  }
  return true;
}

namespace {

template <typename T>
void AppendAttribute(std::vector<T>* mine, const std::vector<T>& theirs, bool keep) {
  if (keep) {
    mine->insert(mine->end(), theirs.begin(), theirs.end());
  } else {
    mine->clear();
  }
}

}  // namespace

void Mesh::Append(const Mesh& other) {
  const bool was_empty = vertices.empty() && triangles.empty();
  const int offset = static_cast<int>(vertices.size());
  auto keep = [&](const auto& mine, const auto& theirs) {
    return !theirs.empty() && (was_empty || !mine.empty());
  };
  const bool keep_colors = keep(colors, other.colors);
  const bool keep_normals = keep(normals, other.normals);
  const bool keep_uvs = keep(uvs, other.uvs);
  const bool keep_materials = keep(material_ids, other.material_ids);
  vertices.insert(vertices.end(), other.vertices.begin(), other.vertices.end());
  for (const Eigen::Vector3i& t : other.triangles) triangles.push_back(t.array() + offset);
  AppendAttribute(&colors, other.colors, keep_colors);
  AppendAttribute(&normals, other.normals, keep_normals);
  AppendAttribute(&uvs, other.uvs, keep_uvs);
  AppendAttribute(&material_ids, other.material_ids, keep_materials);
}

}  // namespace scanmerge::geom
