// A small glTF 2.0 scene builder: point clouds, meshes, line sets, cameras and markers as named
// nodes in one binary buffer, written as a single .glb (atomic). It is what `scanmerge export`
// writes export/scene.glb with and what plan/plan.glb is made of; anything that wants a scene a
// viewer (Blender, three.js, MeshLab, the Khronos sample viewer) opens can use it.
//
// Frames. Every node is placed in its parent's frame; the top-level nodes hang under one root
// node "world" whose rotation turns the world's up direction (options.world_up, +Z in the
// synthetic world) onto glTF's +Y, so that viewers show the scene upright. Points, vertices and
// positions given to Add* are in the frame of the node they create (for AddPoints, the frame the
// `parent_from_points` transform maps from).
//
// Cameras. COLMAP's camera frame has x right, y down, z forward; glTF's has x right, y up and looks
// down -Z. A camera node's transform is therefore parent_from_cam * cam_from_gltf with
// cam_from_gltf = diag(1, -1, -1) (a half turn about x). glTF cameras are ideal pinholes centred
// on the image: yfov = 2 atan(h / (2 fy)), aspectRatio = (w / fx) / (h / fy); the exact
// intrinsics (size, focal lengths, principal point, COLMAP model) go into the camera node's
// `extras`, since glTF has no place for an off-centre principal point or distortion.
//
// Materials. Points, lines and markers are unlit (KHR_materials_unlit): they have no normals to
// light. Meshes use a double-sided metallic-roughness material (an SfM mesh's orientation is not
// to be trusted). Vertex colours go to COLOR_0 as normalized unsigned bytes (VEC4, so that every
// vertex attribute element stays 4-byte aligned as the validator requires).
//
// Metadata. Every node and the scene take `extras`, given as the text of a JSON object.
//
// tinygltf's implementation is compiled into this library without its image codecs; code that
// reads a GLB back through <tiny_gltf.h> (the tests) defines TINYGLTF_NO_STB_IMAGE,
// TINYGLTF_NO_STB_IMAGE_WRITE and TINYGLTF_NO_EXTERNAL_IMAGE before including it.
#pragma once

#include <memory>
#include <span>
#include <string>
#include <utility>
#include <vector>

#include <Eigen/Core>

#include "geom/camera.h"
#include "geom/mesh.h"
#include "geom/point_cloud.h"
#include "geom/rigid3.h"

namespace scanmerge::render {

struct GltfSceneOptions {
  // Up direction of the world frame; the root node rotates it onto glTF's +Y.
  Eigen::Vector3d world_up = Eigen::Vector3d::UnitZ();
  // Clip planes of every camera, in metres (glTF needs both for a finite perspective).
  double camera_near = 0.05;
  double camera_far = 1000.0;
  // Throws std::invalid_argument unless world_up is finite and non-zero and
  // 0 < camera_near < camera_far < inf.
  void Check() const;
};

// What every node has: a name (viewers show it; keep it unique and meaningful), a parent (a node
// returned by an earlier Add*, or kWorld) and metadata.
struct GltfNodeInfo {
  static constexpr int kWorld = -1;
  GltfNodeInfo(std::string node_name, int parent_node = kWorld, std::string extras = "")
      : name(std::move(node_name)), parent(parent_node), extras_json(std::move(extras)) {}
  std::string name;
  int parent = kWorld;
  // Text of a JSON object for the node's `extras`; empty for none. Throws std::invalid_argument in
  // Add* when it is not an object.
  std::string extras_json;
};

// One marker of AddMarkers: a small octahedron at `position` (in the marker group's frame).
struct GltfMarker {
  std::string name;
  Eigen::Vector3d position = Eigen::Vector3d::Zero();
  std::string extras_json;
};

struct GltfSceneSummary {
  int nodes = 0;  // including the root "world"
  int meshes = 0;
  int cameras = 0;
  int64_t points = 0;     // vertices of POINTS primitives
  int64_t triangles = 0;  // of meshes and markers
  int64_t buffer_bytes = 0;
};

class GltfSceneBuilder {
 public:
  // Throws std::invalid_argument for options that fail Check().
  explicit GltfSceneBuilder(const GltfSceneOptions& options = {});
  ~GltfSceneBuilder();
  GltfSceneBuilder(const GltfSceneBuilder&) = delete;
  GltfSceneBuilder& operator=(const GltfSceneBuilder&) = delete;

  // Each Add* returns the index of the node it made (a parent for later nodes). They throw
  // std::invalid_argument for a parent that does not exist, extras that are not a JSON object, a
  // non-finite coordinate or transform, and for geometry that is empty or inconsistent.

  // An empty node that groups others ("scans", "cameras"), at parent_from_group.
  int AddGroup(const GltfNodeInfo& info, const geom::Sim3& parent_from_group = {});
  // A POINTS primitive with COLOR_0 when `colors` is not empty (then as long as `points`), the
  // node at parent_from_points (a scan's node carries its sfm_from_scan this way).
  int AddPoints(const GltfNodeInfo& info, std::span<const Eigen::Vector3f> points,
                std::span<const geom::Rgb8> colors, const geom::Sim3& parent_from_points = {});
  // A TRIANGLES primitive with the mesh's normals and vertex colours where it has them, else in
  // `color`.
  int AddMesh(const GltfNodeInfo& info, const geom::Mesh& mesh, const geom::Rgb8& color,
              const geom::Sim3& parent_from_mesh = {});
  // A LINES primitive: segment k runs from endpoints[2k] to endpoints[2k + 1].
  int AddLines(const GltfNodeInfo& info, std::span<const Eigen::Vector3f> endpoints,
               const geom::Rgb8& color);
  // A perspective camera at the pose `cam_from_parent` (COLMAP convention; converted as the header
  // comment says). Throws std::invalid_argument for a camera that is not valid.
  int AddCamera(const GltfNodeInfo& info, const geom::Camera& camera,
                const geom::Rigid3& cam_from_parent);
  // A group node with one child per marker, all sharing one octahedron mesh `size` metres across.
  int AddMarkers(const GltfNodeInfo& info, std::span<const GltfMarker> markers,
                 const geom::Rgb8& color, double size);
  // The scene's `extras` (text of a JSON object).
  void SetSceneExtras(const std::string& extras_json);

  GltfSceneSummary Summary() const;
  // Writes the scene as binary glTF through an AtomicFile. Throws scanmerge::Error naming the path
  // when it cannot be written.
  void WriteGlb(const std::string& path) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// The 4 edges from the centre to the image corners and the 4 of the image rectangle, at `depth`
// metres in front of the camera, as endpoint pairs in the parent frame of cam_from_parent (for
// AddLines; glTF viewers draw cameras as nothing). Throws std::invalid_argument for an invalid
// camera or depth <= 0.
std::vector<Eigen::Vector3f> CameraFrustumSegments(const geom::Camera& camera,
                                                   const geom::Rigid3& cam_from_parent,
                                                   double depth);

}  // namespace scanmerge::render
