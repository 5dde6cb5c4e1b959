// A synthetic world: one triangle mesh with procedural materials and per-face labels, plus what
// capture planning and rendering need beside it: the walkable ground, the doors, the halls and the
// light. SceneBuilder assembles one from primitives; the temple generator (sim/temple.h) is its
// main user.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "geom/mesh.h"
#include "sim/texture.h"

namespace scanmerge::sim {

// Per-face label bits (Scene::face_labels).
enum FaceLabel : uint8_t {
  kLowTexture = 1 << 0,  // material richness below kLowTextureRichness (plain plaster, lamps)
  kComplex = 1 << 1,     // part of a structure of many small pieces: bracket sets, rafters, statues
  kIndoor = 1 << 2,      // inside a hall: within its walls, between floor and roof underside
};

// Ground where a capture rig may stand: an axis-aligned rectangle minus obstacles. Both the
// rectangle and the obstacles already include the station clearance, so any point of the region is
// a valid station.
struct GroundRegion {
  std::string name;
  bool indoor = false;
  int hall = -1;   // index into Scene::halls; -1 outdoors
  double z = 0.0;  // height of the ground (a hall's floor)
  Eigen::AlignedBox2d outer;
  std::vector<Eigen::AlignedBox2d> holes;  // columns, altars, platforms, steles, ...

  bool Contains(const Eigen::Vector2d& xy) const;
  // The rectangle's area minus the union of the holes inside it.
  double Area() const;
};

// An opening joining outdoors and a hall's interior.
struct Door {
  int hall = -1;
  Eigen::Vector3d bottom_center = Eigen::Vector3d::Zero();  // middle of the threshold, floor height
  Eigen::Vector3d outward = Eigen::Vector3d::UnitY();  // horizontal unit vector towards outdoors
  double width = 0.0;                                  // clear opening
  double height = 0.0;
  double depth = 0.0;  // thickness of the wall the opening passes through
};

// A hall's enclosed volume: inside the walls (XY), above the floor and below the roof underside,
// whose height rises by `roof_slope` per metre of distance inside the outer wall line (towards the
// ridge).
struct Hall {
  std::string name;
  Eigen::AlignedBox2d platform;     // XY footprint of the stone platform, steps excluded
  Eigen::AlignedBox2d walls_outer;  // outer faces of the walls
  Eigen::AlignedBox2d interior;     // inner faces of the walls
  double floor_z = 0.0;
  double roof_base_z = 0.0;  // underside height on the outer wall line
  double roof_slope = 0.0;
  bool hip = true;     // hip roof: slopes rise from all four walls; gable: only across `slope_axis`
  int slope_axis = 1;  // gable only: 0 = the slopes rise along x, 1 = along y

  double UndersideZ(const Eigen::Vector2d& xy) const;
  bool InteriorContains(const Eigen::Vector3d& p, double tolerance) const;
};

// Light for the renderer (relative units; 1 = the sun on a surface facing it). Interiors get no sun
// and a dim share of the outdoor light: a renderer without global illumination scales the ambient
// light on kIndoor faces by interior_level.
struct Lighting {
  Eigen::Vector3d sun_direction =
      Eigen::Vector3d(0.0, -0.6, 0.8);  // unit, from the scene to the sun
  Eigen::Vector3f sun_color = Eigen::Vector3f(1.0f, 0.95f, 0.86f);
  Eigen::Vector3f sky_color = Eigen::Vector3f(0.72f, 0.82f, 1.0f);
  float sun_intensity = 1.0f;
  float sky_intensity = 0.3f;
  float interior_level = 0.08f;  // ambient indoors / ambient outdoors
};

struct Scene {
  // Per-vertex uvs in metres of surface; vertices are not shared between faces of different planes,
  // so each face's uvs are its own. Normals are left empty: use the face normal (counter-clockwise
  // outwards).
  geom::Mesh mesh;
  std::vector<Material> materials;   // indexed by mesh.material_ids
  std::vector<uint8_t> face_labels;  // FaceLabel bits per face
  std::vector<Hall> halls;
  std::vector<GroundRegion> ground;
  std::vector<Door> doors;
  Eigen::AlignedBox3d bounds;  // of the mesh
  Lighting lighting;

  // Every per-face and per-vertex array sized to the mesh, every index and material id in range.
  bool IsConsistent() const;
  // Total area of the faces having all bits of `all_of` (0: every face).
  double LabelledArea(uint8_t all_of) const;
  // The index of the first ground region containing xy, or -1.
  int FindGroundRegion(const Eigen::Vector2d& xy) const;
  // The index of the material called `name`, or -1.
  int FindMaterial(const std::string& name) const;
};

// An oriented box: centre, unit axes (columns of `axes`) and half extents along them.
struct Box {
  Eigen::Vector3d center = Eigen::Vector3d::Zero();
  Eigen::Matrix3d axes = Eigen::Matrix3d::Identity();
  Eigen::Vector3d half_size = Eigen::Vector3d::Constant(0.5);

  static Box Aligned(const Eigen::Vector3d& min, const Eigen::Vector3d& max);
};

// Faces of a box, by the axis they face (in the box's own axes), to leave out faces that touch a
// neighbour.
enum BoxFace : uint8_t {
  kMinX = 1 << 0,
  kMaxX = 1 << 1,
  kMinY = 1 << 2,
  kMaxY = 1 << 3,
  kMinZ = 1 << 4,
  kMaxZ = 1 << 5,
  kAllFaces = 0x3f,
};

// A bumpy ellipsoid: an icosphere subdivided `subdivisions` times (20 * 4^s faces), each vertex
// pushed along its radius by `bump` * (2 n - 1) of 3-D value noise n at `bump_frequency` features
// per unit radius. With bump = 0 it approximates a plain ellipsoid.
struct Ellipsoid {
  Eigen::Vector3d center = Eigen::Vector3d::Zero();
  Eigen::Vector3d radii = Eigen::Vector3d::Ones();
  int subdivisions = 3;
  double bump = 0.0;
  double bump_frequency = 3.0;
  uint32_t seed = 0;
};

// Appends primitives to a Scene in a local frame (world = rotation * local + translation). Every
// planar face gets its own vertices and uvs = metres along two in-plane axes, anchored in the world
// so that coplanar neighbours continue each other's pattern. kLowTexture is set from the material's
// richness; Finish() sets kIndoor from the scene's halls and computes the bounds.
class SceneBuilder {
 public:
  explicit SceneBuilder(Scene* scene);

  // Returns the material's id.
  int AddMaterial(const Material& material);
  void SetTransform(const Eigen::Matrix3d& rotation, const Eigen::Vector3d& translation);
  void ResetTransform();

  // A convex planar polygon, corners counter-clockwise seen from the side it faces; u runs along
  // `u_axis` (projected into the plane), v along normal x u.
  void AddPolygon(const std::vector<Eigen::Vector3d>& corners, const Eigen::Vector3d& u_axis,
                  int material, uint8_t labels);
  // Each face's u runs along the longer of its two box axes (a beam's grain follows the beam).
  void AddBox(const Box& box, int material, uint8_t labels, uint8_t faces = kAllFaces);
  // A convex polygon (counter-clockwise seen from the side `extrusion` points away from) swept
  // along `extrusion`; `caps` adds the two end polygons.
  void AddPrism(const std::vector<Eigen::Vector3d>& base, const Eigen::Vector3d& extrusion,
                int material, uint8_t labels, bool caps);
  // Per-face uvs by projection onto the plane of the face normal's dominant axis.
  void AddEllipsoid(const Ellipsoid& ellipsoid, int material, uint8_t labels);

  // Labels indoor faces and sets the bounds; call once, after the halls are recorded in the scene.
  void Finish();

 private:
  void AddTriangle(const Eigen::Vector3d& a, const Eigen::Vector3d& b, const Eigen::Vector3d& c,
                   const Eigen::Vector2d& ta, const Eigen::Vector2d& tb, const Eigen::Vector2d& tc,
                   int material, uint8_t labels);

  Scene* scene_;
  std::vector<bool> low_texture_;  // per material
  Eigen::Matrix3d rotation_ = Eigen::Matrix3d::Identity();
  Eigen::Vector3d translation_ = Eigen::Vector3d::Zero();
};

}  // namespace scanmerge::sim
