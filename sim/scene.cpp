#include "sim/scene.h"

#include <algorithm>
#include <array>
#include <map>
#include <utility>

namespace scanmerge::sim {

bool GroundRegion::Contains(const Eigen::Vector2d& xy) const {
  if (!outer.contains(xy)) return false;
  for (const Eigen::AlignedBox2d& hole : holes) {
    if (hole.contains(xy)) return false;
  }
  return true;
}

double GroundRegion::Area() const {
  if (outer.isEmpty()) return 0.0;
  // Exact for rectangles: cut the outer box along every hole edge and keep the cells no hole
  // covers.
  std::vector<double> xs = {outer.min().x(), outer.max().x()};
  std::vector<double> ys = {outer.min().y(), outer.max().y()};
  for (const Eigen::AlignedBox2d& hole : holes) {
    for (double x : {hole.min().x(), hole.max().x()}) xs.push_back(std::clamp(x, xs[0], xs[1]));
    for (double y : {hole.min().y(), hole.max().y()}) ys.push_back(std::clamp(y, ys[0], ys[1]));
  }
  std::sort(xs.begin(), xs.end());
  std::sort(ys.begin(), ys.end());
  double area = 0.0;
  for (size_t i = 0; i + 1 < xs.size(); ++i) {
    for (size_t j = 0; j + 1 < ys.size(); ++j) {
      const double w = xs[i + 1] - xs[i], h = ys[j + 1] - ys[j];
      if (w <= 0.0 || h <= 0.0) continue;
      const Eigen::Vector2d mid(0.5 * (xs[i] + xs[i + 1]), 0.5 * (ys[j] + ys[j + 1]));
      const bool covered =
          std::any_of(holes.begin(), holes.end(),
                      [&](const Eigen::AlignedBox2d& hole) { return hole.contains(mid); });
      if (!covered) area += w * h;
    }
  }
  return area;
}

double Hall::UndersideZ(const Eigen::Vector2d& xy) const {
  const double dx = std::min(xy.x() - walls_outer.min().x(), walls_outer.max().x() - xy.x());
  const double dy = std::min(xy.y() - walls_outer.min().y(), walls_outer.max().y() - xy.y());
  const double d = hip ? std::min(dx, dy) : (slope_axis == 0 ? dx : dy);
  return roof_base_z + roof_slope * d;
}

bool Hall::InteriorContains(const Eigen::Vector3d& p, double tolerance) const {
  const Eigen::Vector2d xy = p.head<2>();
  const Eigen::Vector2d margin = Eigen::Vector2d::Constant(tolerance);
  if (!Eigen::AlignedBox2d(interior.min() - margin, interior.max() + margin).contains(xy))
    return false;
  return p.z() >= floor_z - tolerance && p.z() <= UndersideZ(xy) + tolerance;
}

bool Scene::IsConsistent() const {
  if (!mesh.IsConsistent() || mesh.uvs.size() != mesh.NumVertices() ||
      mesh.material_ids.size() != mesh.NumFaces() || face_labels.size() != mesh.NumFaces()) {
    return false;
  }
  const int32_t num_materials = static_cast<int32_t>(materials.size());
  return std::all_of(mesh.material_ids.begin(), mesh.material_ids.end(),
                     [&](int32_t id) { return id >= 0 && id < num_materials; });
}

double Scene::LabelledArea(uint8_t all_of) const {
  double area = 0.0;
  for (size_t f = 0; f < mesh.NumFaces(); ++f) {
    if ((face_labels[f] & all_of) == all_of) area += mesh.FaceArea(f);
  }
  return area;
}

int Scene::FindGroundRegion(const Eigen::Vector2d& xy) const {
  for (size_t i = 0; i < ground.size(); ++i) {
    if (ground[i].Contains(xy)) return static_cast<int>(i);
  }
  return -1;
}

int Scene::FindMaterial(const std::string& name) const {
  for (size_t i = 0; i < materials.size(); ++i) {
    if (materials[i].name == name) return static_cast<int>(i);
  }
  return -1;
}

Box Box::Aligned(const Eigen::Vector3d& min, const Eigen::Vector3d& max) {
  Box box;
  box.center = 0.5 * (min + max);
  box.half_size = 0.5 * (max - min);
  return box;
}

SceneBuilder::SceneBuilder(Scene* scene) : scene_(scene) {
  for (const Material& material : scene_->materials) {
    low_texture_.push_back(TextureRichness(material, kRichnessSpacing) < kLowTextureRichness);
  }
}

int SceneBuilder::AddMaterial(const Material& material) {
  scene_->materials.push_back(material);
  low_texture_.push_back(TextureRichness(material, kRichnessSpacing) < kLowTextureRichness);
  return static_cast<int>(scene_->materials.size()) - 1;
}

void SceneBuilder::SetTransform(const Eigen::Matrix3d& rotation,
                                const Eigen::Vector3d& translation) {
  rotation_ = rotation;
  translation_ = translation;
}

void SceneBuilder::ResetTransform() {
  SetTransform(Eigen::Matrix3d::Identity(), Eigen::Vector3d::Zero());
}

void SceneBuilder::AddTriangle(const Eigen::Vector3d& a, const Eigen::Vector3d& b,
                               const Eigen::Vector3d& c, const Eigen::Vector2d& ta,
                               const Eigen::Vector2d& tb, const Eigen::Vector2d& tc, int material,
                               uint8_t labels) {
  geom::Mesh& mesh = scene_->mesh;
  const int first = static_cast<int>(mesh.vertices.size());
  for (const Eigen::Vector3d* p : {&a, &b, &c}) mesh.vertices.push_back(p->cast<float>());
  for (const Eigen::Vector2d* t : {&ta, &tb, &tc}) mesh.uvs.push_back(t->cast<float>());
  mesh.triangles.emplace_back(first, first + 1, first + 2);
  mesh.material_ids.push_back(material);
  scene_->face_labels.push_back(labels | (low_texture_[material] ? kLowTexture : 0));
}

void SceneBuilder::AddPolygon(const std::vector<Eigen::Vector3d>& corners,
                              const Eigen::Vector3d& u_axis, int material, uint8_t labels) {
  if (corners.size() < 3) return;
  std::vector<Eigen::Vector3d> world;
  world.reserve(corners.size());
  for (const Eigen::Vector3d& p : corners) world.push_back(rotation_ * p + translation_);
  // Newell's normal: robust for any planar polygon.
  Eigen::Vector3d normal = Eigen::Vector3d::Zero();
  for (size_t i = 0; i < world.size(); ++i) normal += world[i].cross(world[(i + 1) % world.size()]);
  if (normal.norm() < 1e-12) return;
  normal.normalize();
  const Eigen::Vector3d u_world = rotation_ * u_axis;
  Eigen::Vector3d u = u_world - u_world.dot(normal) * normal;
  if (u.norm() < 1e-9) u = normal.unitOrthogonal();
  u.normalize();
  const Eigen::Vector3d v = normal.cross(u);

  geom::Mesh& mesh = scene_->mesh;
  const int first = static_cast<int>(mesh.vertices.size());
  for (const Eigen::Vector3d& p : world) {
    mesh.vertices.push_back(p.cast<float>());
    mesh.uvs.emplace_back(static_cast<float>(p.dot(u)), static_cast<float>(p.dot(v)));
  }
  const uint8_t face_labels = labels | (low_texture_[material] ? kLowTexture : 0);
  for (size_t i = 1; i + 1 < world.size(); ++i) {
    if ((world[i] - world[0]).cross(world[i + 1] - world[0]).norm() < 2e-10) continue;
    mesh.triangles.emplace_back(first, first + static_cast<int>(i),
                                first + static_cast<int>(i) + 1);
    mesh.material_ids.push_back(material);
    scene_->face_labels.push_back(face_labels);
  }
}

void SceneBuilder::AddBox(const Box& box, int material, uint8_t labels, uint8_t faces) {
  // Left-handed axes would turn every face inside out.
  const double handedness = box.axes.determinant() < 0.0 ? -1.0 : 1.0;
  for (int k = 0; k < 3; ++k) {
    const int i = (k + 1) % 3, j = (k + 2) % 3;
    const Eigen::Vector3d ai = box.axes.col(i) * box.half_size[i];
    const Eigen::Vector3d aj = box.axes.col(j) * box.half_size[j];
    const Eigen::Vector3d u_axis =
        box.half_size[i] >= box.half_size[j] ? box.axes.col(i) : box.axes.col(j);
    for (int side = 0; side < 2; ++side) {
      if (!(faces & (1 << (2 * k + side)))) continue;
      const double sign = side == 0 ? -1.0 : 1.0;
      const Eigen::Vector3d c = box.center + sign * box.axes.col(k) * box.half_size[k];
      std::vector<Eigen::Vector3d> quad = {c - ai - aj, c + ai - aj, c + ai + aj, c - ai + aj};
      if (sign * handedness < 0.0) std::reverse(quad.begin(), quad.end());
      AddPolygon(quad, u_axis, material, labels);
    }
  }
}

void SceneBuilder::AddPrism(const std::vector<Eigen::Vector3d>& base,
                            const Eigen::Vector3d& extrusion, int material, uint8_t labels,
                            bool caps) {
  if (base.size() < 3) return;
  std::vector<Eigen::Vector3d> bottom = base;
  Eigen::Vector3d normal = Eigen::Vector3d::Zero();
  for (size_t i = 0; i < bottom.size(); ++i)
    normal += bottom[i].cross(bottom[(i + 1) % bottom.size()]);
  if (normal.dot(extrusion) > 0.0) std::reverse(bottom.begin(), bottom.end());  // bottom faces away
  const size_t n = bottom.size();
  for (size_t i = 0; i < n; ++i) {
    const Eigen::Vector3d& p = bottom[i];
    const Eigen::Vector3d& q = bottom[(i + 1) % n];
    const Eigen::Vector3d edge = q - p;
    const Eigen::Vector3d u_axis = extrusion.norm() >= edge.norm() ? extrusion : edge;
    AddPolygon({p, p + extrusion, q + extrusion, q}, u_axis, material, labels);
  }
  if (!caps) return;
  const Eigen::Vector3d u_axis = bottom[1] - bottom[0];
  AddPolygon(bottom, u_axis, material, labels);
  std::vector<Eigen::Vector3d> top;
  for (auto it = bottom.rbegin(); it != bottom.rend(); ++it) top.push_back(*it + extrusion);
  AddPolygon(top, u_axis, material, labels);
}

void SceneBuilder::AddEllipsoid(const Ellipsoid& e, int material, uint8_t labels) {
  // Icosahedron, faces counter-clockwise seen from outside.
  const double t = (1.0 + std::sqrt(5.0)) / 2.0;
  std::vector<Eigen::Vector3d> unit = {{-1, t, 0}, {1, t, 0}, {-1, -t, 0}, {1, -t, 0},
                                       {0, -1, t}, {0, 1, t}, {0, -1, -t}, {0, 1, -t},
                                       {t, 0, -1}, {t, 0, 1}, {-t, 0, -1}, {-t, 0, 1}};
  for (Eigen::Vector3d& p : unit) p.normalize();
  std::vector<std::array<int, 3>> faces = {
      {0, 11, 5},  {0, 5, 1},  {0, 1, 7},  {0, 7, 10}, {0, 10, 11}, {1, 5, 9}, {5, 11, 4},
      {11, 10, 2}, {10, 7, 6}, {7, 1, 8},  {3, 9, 4},  {3, 4, 2},   {3, 2, 6}, {3, 6, 8},
      {3, 8, 9},   {4, 9, 5},  {2, 4, 11}, {6, 2, 10}, {8, 6, 7},   {9, 8, 1}};
  for (int level = 0; level < e.subdivisions; ++level) {
    std::map<std::pair<int, int>, int> midpoint;
    auto middle = [&](int a, int b) {
      const std::pair<int, int> key = std::minmax(a, b);
      const auto [it, inserted] = midpoint.emplace(key, static_cast<int>(unit.size()));
      if (inserted) unit.push_back((unit[a] + unit[b]).normalized());
      return it->second;
    };
    std::vector<std::array<int, 3>> finer;
    finer.reserve(faces.size() * 4);
    for (const auto& f : faces) {
      const int ab = middle(f[0], f[1]), bc = middle(f[1], f[2]), ca = middle(f[2], f[0]);
      finer.push_back({f[0], ab, ca});
      finer.push_back({f[1], bc, ab});
      finer.push_back({f[2], ca, bc});
      finer.push_back({ab, bc, ca});
    }
    faces = std::move(finer);
  }
  std::vector<Eigen::Vector3d> world(unit.size());
  for (size_t i = 0; i < unit.size(); ++i) {
    const Eigen::Vector3d& q = unit[i];
    const Eigen::Vector3d f = q * e.bump_frequency;
    const double n = ValueNoise(static_cast<float>(f.x()), static_cast<float>(f.y()),
                                static_cast<float>(f.z()), e.seed);
    const double scale = 1.0 + e.bump * (2.0 * n - 1.0);
    world[i] = rotation_ * (e.center + e.radii.cwiseProduct(q) * scale) + translation_;
  }
  for (const auto& f : faces) {
    const Eigen::Vector3d &a = world[f[0]], &b = world[f[1]], &c = world[f[2]];
    const Eigen::Vector3d normal = (b - a).cross(c - a);
    if (normal.norm() < 2e-10) continue;
    int axis = 0;
    normal.cwiseAbs().maxCoeff(&axis);
    const int i = (axis + 1) % 3, j = (axis + 2) % 3;
    auto uv = [&](const Eigen::Vector3d& p) { return Eigen::Vector2d(p[i], p[j]); };
    AddTriangle(a, b, c, uv(a), uv(b), uv(c), material, labels);
  }
}

void SceneBuilder::Finish() {
  geom::Mesh& mesh = scene_->mesh;
  for (size_t f = 0; f < mesh.NumFaces(); ++f) {
    const Eigen::Vector3d center = mesh.FaceCenter(f);
    for (const Hall& hall : scene_->halls) {
      if (hall.InteriorContains(center, 0.01)) {
        scene_->face_labels[f] |= kIndoor;
        break;
      }
    }
  }
  scene_->bounds.setEmpty();
  for (const Eigen::Vector3f& v : mesh.vertices) scene_->bounds.extend(v.cast<double>());
}

}  // namespace scanmerge::sim
